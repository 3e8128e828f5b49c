#!/usr/bin/env bash
# The scene zoo through the real transcode pipeline: one row per scene, mean and worst,
# a contact sheet per scene. Arguments go to `dtm-scenes eval` (default: --split all).
#   scripts/eval.sh --split dev                # tune on this half
#   scripts/eval.sh --split test --json t.json # report on this half
# Sheets and JSON land in target/eval/ unless given.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-debian.sh
export PATH="$HOME/.cargo/bin:$PATH"
scripts/fetch-footage.sh >/dev/null
cargo build --release --bin dtm-scenes -q
mkdir -p target/eval
extra=()
case " $* " in *" --sheets"*) ;; *) extra+=(--sheets target/eval/sheets) ;; esac
case " $* " in *" --json"*) ;; *) extra+=(--json target/eval/scores.json) ;; esac
exec target/release/dtm-scenes eval "${extra[@]}" "$@"
