#!/usr/bin/env bash
# Soak: a 10-minute generated 640×480 clip through `transcode` (release build): flat
# memory (RSS sampled twice a second; printed at 1, 5 and 10 minutes of content), no
# frame lost, exact duration. Usage: scripts/soak.sh [seconds of content, default 600]
set -euo pipefail
cd "$(dirname "$0")/.."
export DTM_SOAK_SECONDS=${1:-${DTM_SOAK_SECONDS:-600}}
lock=()
[ -e /work/build.lock ] && command -v flock >/dev/null && lock=(flock /work/build.lock)
"${lock[@]}" cargo test --release --test soak --no-run
cargo test --release --test soak -- --ignored --nocapture 2>&1 | grep -v '^$'
