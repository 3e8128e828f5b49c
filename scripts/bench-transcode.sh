#!/usr/bin/env bash
# End-to-end speed, side by side: `dtm-retarget transcode` against a bare `ffmpeg -c:v
# libx264` of the same clip with the same encoder settings, on an H.264 input at 640×480
# and 1280×720 (what users' clips are) and on the FFV1 original at 640×480. Each pair
# runs three times, alternating; the table gives the medians of wall-clock time and of
# CPU time (user + system of the process and its threads), and the speed ratios
# (bare FFmpeg's time / ours: 1 = as fast). Run it on a quiet machine.
# With --threads it times ours alone on the two H.264 inputs for each choice of
# `input.decoder_threads` and `encoder.threads` (0 = FFmpeg's and x264's own choice).
# Usage: scripts/bench-transcode.sh [--threads] [preset] [crf]
set -euo pipefail
cd "$(dirname "$0")/.."
mode=compare
if [ "${1:-}" = "--threads" ]; then
  mode=threads
  shift
fi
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
ffmpeg -v error -y -i "$dir/demo/performer.mkv" -c:v libx264 -preset medium -crf 16 \
  -pix_fmt yuv420p "$dir/h264-640.mp4"
ffmpeg -v error -y -i "$dir/demo/performer.mkv" -vf scale=1280:720 -c:v libx264 -preset medium \
  -crf 16 -pix_fmt yuv420p "$dir/h264-1280.mp4"
ffmpeg -v error -y -i "$dir/demo/subject.png" -vf scale=1280:720 "$dir/subject-1280.png"
python3 - "$bin" "$dir" "$preset" "$crf" "$mode" <<'PY'
import os, resource, statistics, subprocess, sys, time
bin, d, preset, crf, mode = sys.argv[1:]
cases = [
    ("H.264 640×480", f"{d}/h264-640.mp4", f"{d}/demo/subject.png"),
    ("H.264 1280×720", f"{d}/h264-1280.mp4", f"{d}/subject-1280.png"),
    ("FFV1 640×480", f"{d}/demo/performer.mkv", f"{d}/demo/subject.png"),
]

def timed(cmd):
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    t1 = time.monotonic()
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return t1 - t0, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)

def ours(clip, still, *sets):
    extra = [a for s in sets for a in ("--set", s)]
    return timed([bin, "transcode", "--performer", clip, "--subject", still,
                  "--output", f"{d}/ours.mp4", "--no-audio", "--quiet",
                  "--set", f"encoder.preset={preset}", "--set", f"encoder.crf={crf}", *extra])

if mode == "threads":
    grid = [(dec, enc) for dec in (0, 1, 2) for enc in (0, 1, 2)]
    print(f"libx264 -preset {preset} -crf {crf}; medians of 3 rounds over the grid")
    print("| input | decoder_threads | encoder.threads | wall s | CPU s |")
    print("|---|---|---|---|---|")
    for name, clip, still in cases[:2]:
        runs = {g: [] for g in grid}
        for _ in range(3):
            for dec, enc in grid:
                runs[(dec, enc)].append(ours(clip, still, f"input.decoder_threads={dec}",
                                             f"encoder.threads={enc}"))
        for (dec, enc), r in runs.items():
            w, c = statistics.median(x for x, _ in r), statistics.median(x for _, x in r)
            print(f"| {name} | {dec} | {enc} | {w:.2f} | {c:.2f} |")
    sys.exit(0)

print(f"libx264 -preset {preset} -crf {crf}; medians of 3 alternating runs")
print("| input | ffmpeg wall s | ours wall s | wall ratio | ffmpeg CPU s | ours CPU s | CPU ratio |")
print("|---|---|---|---|---|---|---|")
for name, clip, still in cases:
    ff, us = [], []
    for _ in range(3):
        ff.append(timed(["ffmpeg", "-v", "error", "-y", "-i", clip, "-c:v", "libx264",
                         "-preset", preset, "-crf", crf, "-pix_fmt", "yuv420p", "-an",
                         f"{d}/ffmpeg.mp4"]))
        us.append(ours(clip, still))
    fw, fc = statistics.median(w for w, _ in ff), statistics.median(c for _, c in ff)
    uw, uc = statistics.median(w for w, _ in us), statistics.median(c for _, c in us)
    print(f"| {name} | {fw:.2f} | {uw:.2f} | {fw / uw:.2f} | {fc:.2f} | {uc:.2f} | {fc / uc:.2f} |")
PY
