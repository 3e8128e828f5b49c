#!/usr/bin/env bash
# Runs the whole test suite on a fresh Debian 12 machine: installs what is missing,
# fetches the real sample footage, then `cargo test`, a short fuzz run of every fuzz
# target (scripts/fuzz.sh) and the 10-minute soak (scripts/soak.sh).
# DTM_SKIP_FUZZ=1 / DTM_SKIP_SOAK=1 skip those two steps (local runs).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-debian.sh
export PATH="$HOME/.cargo/bin:$PATH"
DTM_VTEST=$(scripts/fetch-footage.sh)
export DTM_VTEST DTM_REQUIRE_FOOTAGE=1
cargo test --workspace --all-targets "$@"
cargo test --workspace --doc
# Without the preview window (the `window` feature, on by default), it still builds.
cargo check --workspace --no-default-features --all-targets
step() {
  local t0=$SECONDS
  "$@"
  echo "== $* took $((SECONDS - t0)) s" >&2
}
[ -n "${DTM_SKIP_FUZZ:-}" ] || step scripts/fuzz.sh "${DTM_FUZZ_SECONDS:-45}"
[ -n "${DTM_SKIP_SOAK:-}" ] || step scripts/soak.sh
