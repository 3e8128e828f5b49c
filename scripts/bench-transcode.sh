#!/usr/bin/env bash
# End-to-end speed, side by side in one run: `dtm-retarget transcode` of a 640×480 clip
# against a plain `ffmpeg -c:v libx264` of the same clip with the same encoder settings.
# Usage: scripts/bench-transcode.sh [preset] [crf]
set -euo pipefail
cd "$(dirname "$0")/.."
preset=${1:-veryfast}
crf=${2:-18}
scripts/setup-debian.sh
export PATH="$HOME/.cargo/bin:$PATH"
cargo build --release --quiet
bin=target/release/dtm-retarget
dir=target/bench-transcode
rm -rf "$dir" && mkdir -p "$dir"
# The demo renders the built-in 640×480 performer clip (FFV1) and a subject still.
"$bin" demo --output-dir "$dir/demo" --quiet
clip="$dir/demo/performer.mkv"
frames=$(ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames -of csv=p=0 "$clip")
t0=$(date +%s.%N)
ffmpeg -v error -y -i "$clip" -c:v libx264 -preset "$preset" -crf "$crf" -pix_fmt yuv420p "$dir/ffmpeg.mp4"
t1=$(date +%s.%N)
"$bin" transcode --performer "$clip" --subject "$dir/demo/subject.png" --output "$dir/out.mp4" \
  --set encoder.preset="$preset" --set encoder.crf="$crf" --stats --stats-json "$dir/stats.json" --quiet
t2=$(date +%s.%N)
python3 - "$frames" "$t0" "$t1" "$t2" <<'PY'
import sys
n, t0, t1, t2 = int(sys.argv[1]), *map(float, sys.argv[2:])
f, d = n / (t1 - t0), n / (t2 - t1)
print(f"ffmpeg libx264:        {f:7.1f} fps ({t1 - t0:.2f} s for {n} frames)")
print(f"dtm-retarget transcode: {d:7.1f} fps ({t2 - t1:.2f} s, process start to exit)")
print(f"ratio: {d / f:.2f} (target >= 0.5)")
PY
