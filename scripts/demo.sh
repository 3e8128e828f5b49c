#!/usr/bin/env bash
# Renders the built-in scene and runs the main job on it; results in demo-output/.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-debian.sh
export PATH="$HOME/.cargo/bin:$PATH"
cargo run --release --quiet -- demo --output-dir demo-output --stats "$@"
