#!/usr/bin/env bash
# Builds the cargo-fuzz targets (fuzz/) and runs each for a short, fixed time.
# Usage: scripts/fuzz.sh [seconds per target, default 45] [target...]
# Installs cargo-fuzz and the nightly toolchain when missing. A crash, a panic or an
# input slower than FUZZ_TIMEOUT seconds (default 10; an endless loop) fails the run;
# the reproducer is left in fuzz/artifacts/<target>/.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-45}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(dtm_sequence correspond config_toml)
timeout_s=${FUZZ_TIMEOUT:-10}
lock=()
[ -e /work/build.lock ] && command -v flock >/dev/null && lock=(flock /work/build.lock)

# cargo-fuzz wants a nightly toolchain; without one (and none to be had), the stable
# one with RUSTC_BOOTSTRAP=1 builds the same targets.
tc=+nightly
if ! rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
  if ! rustup toolchain install nightly --profile minimal >/dev/null 2>&1; then
    echo "fuzz: no nightly toolchain; using stable with RUSTC_BOOTSTRAP=1" >&2
    tc=+stable
    export RUSTC_BOOTSTRAP=1
  fi
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
  "${lock[@]}" cargo install cargo-fuzz --locked
fi
# No sanitizer: the fuzzed code is safe Rust; this doubles the executions per second.
# The algorithm targets (fuzz/, on dtm-core alone) and the config parser's (fuzz/app/).
fuzz_dir() { [ "$1" = config_toml ] && echo fuzz/app || echo fuzz; }
"${lock[@]}" cargo "$tc" fuzz build -s none
"${lock[@]}" cargo "$tc" fuzz build -s none --fuzz-dir fuzz/app
for t in "${targets[@]}"; do
  corpus=fuzz/corpus/$t
  mkdir -p "$corpus" "fuzz/artifacts/$t"
  start=$(date +%s)
  mkdir -p fuzz/logs; log=fuzz/logs/$t.log
  mkdir -p "fuzz/regressions/$t"
  if ! cargo "$tc" fuzz run -s none --fuzz-dir "$(fuzz_dir "$t")" "$t" "$corpus" "fuzz/seeds/$t" "fuzz/regressions/$t" -- \
      -max_total_time="$secs" -timeout="$timeout_s" -rss_limit_mb=2048 -max_len=8192 \
      -print_final_stats=1 >"$log" 2>&1; then
    tail -n 40 "$log" >&2
    echo "error: fuzz target $t failed (reproducer in fuzz/artifacts/$t/)" >&2
    exit 1
  fi
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo '?')
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 || true)
  echo "fuzz $t: ${execs} executions in $(( $(date +%s) - start )) s, ${cov:-cov: ?}, no crash"
done
