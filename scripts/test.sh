#!/usr/bin/env bash
# Runs the whole test suite on a fresh Debian 12 machine: installs what is missing,
# fetches the real sample footage, then `cargo test`.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-debian.sh
DTM_VTEST=$(scripts/fetch-footage.sh)
export DTM_VTEST DTM_REQUIRE_FOOTAGE=1
cargo test --all-targets "$@"
cargo test --doc
