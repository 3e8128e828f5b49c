#!/usr/bin/env bash
# Live latency and drops: the built-in 640×480 performer clip (and a 1280×720 copy)
# standing in for a 30 fps camera (`live --device clip --realtime --loop`), default
# config, for a fixed time, into the preview window (under Xvfb when there is no
# display) and a recording. Prints capture-to-sink latency p50/p95, drops and fps.
# Usage: scripts/bench-live.sh [seconds [live options for every run...]]
#   e.g. scripts/bench-live.sh 20 --set live.reference_off_thread=false
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-20}
shift || true
extra=("$@")
scripts/setup-debian.sh
export PATH="$HOME/.cargo/bin:$PATH"
cargo build --release --quiet
bin=$PWD/target/release/dtm-retarget
dir=target/bench-live
rm -rf "$dir" && mkdir -p "$dir"
"$bin" demo --output-dir "$dir/demo" --quiet
ffmpeg -v error -y -i "$dir/demo/performer.mkv" -c:v libx264 -preset veryfast -crf 18 \
  -pix_fmt yuv420p "$dir/vga.mp4"
ffmpeg -v error -y -i "$dir/demo/performer.mkv" -vf scale=1280:720 -c:v libx264 -preset veryfast \
  -crf 18 -pix_fmt yuv420p "$dir/hd.mp4"
xvfb_pid=""
if [ -z "${DISPLAY:-}" ]; then
  export DISPLAY=:77
  Xvfb "$DISPLAY" -screen 0 1920x1080x24 -nolisten tcp >/dev/null 2>&1 &
  xvfb_pid=$!
  sleep 1
fi
run() { # name clip extra-args...
  local name=$1 clip=$2
  shift 2
  timeout -s INT "$secs" "$bin" live --device "$clip" --realtime --loop \
    --subject "$dir/demo/subject.png" --stats-json "$dir/$name.json" --quiet "$@" \
    ${extra[@]+"${extra[@]}"} || true
  python3 - "$dir/$name.json" "$name" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
drops = sum(st["dropped"] for st in s["stages"])
lat = s["latency_ms"]
print(f"{sys.argv[2]:<22} {s['frames']:6d} frames {s['fps']:6.1f} fps  latency p50 {lat['p50']:6.1f} ms"
      f"  p95 {lat['p95']:6.1f} ms  max {lat['max']:6.1f} ms  drops {drops}")
for st in s["stages"]:
    print(f"    {st['stage']:<16} mean {st['mean_ms']:6.2f} ms  p95 {st['p95_ms']:6.2f} ms  dropped {st['dropped']}")
PY
}
run "640x480 window" "$dir/vga.mp4" --window
run "640x480 window+record" "$dir/vga.mp4" --window --output "$dir/vga-rec.mp4"
run "1280x720 window" "$dir/hd.mp4" --window
run "1280x720 window+record" "$dir/hd.mp4" --window --output "$dir/hd-rec.mp4"
[ -n "$xvfb_pid" ] && kill "$xvfb_pid" || true
