#!/usr/bin/env python3
"""Peers side by side, in one run, on one core.

1. Background model: on the same generated ground-truth clips (640x480, noise, drift,
   cast shadow; rendered by `dtm-scenes`), OpenCV's MOG2 (default parameters,
   detectShadows on, cv2.setNumThreads(1)) against this project's background stage
   (model + clean-up + largest component + holes + contour, `dtm-scenes
   time-background`, which times the library call in-process). Prints the time ratio
   and the F-measures (pixels, pooled over the frames after the 30 learning frames).
2. Warp of a 640x480 RGBA still with 60 DTM vertices (+ the border anchors = the same
   control points on both sides): ours (`dtm-scenes time-warp`: fit + grid + sampling)
   against cv2.remap (the resampling alone: a lower bound) and cv2's thin-plate spline
   (createThinPlateSplineShapeTransformer: estimateTransformation + warpImage).

Usage: scripts/compare-opencv.py [--clips dance,wave,still,exposure] [--frames N]
Runs itself inside its own virtual environment, target/opencv-venv/, created on the
first run with opencv-contrib-python-headless and numpy from PyPI (the contrib wheel
holds the main modules too, and the shape module for the TPS), so that another OpenCV
wheel installed on the system (the plain opencv-python, which lacks the shape module)
cannot shadow it. Needs python3-venv (installed with apt-get when missing, as root).
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


VENV = ROOT / "target" / "opencv-venv"


def in_venv():
    """Re-runs this script with the Python of target/opencv-venv/, creating it (and
    installing OpenCV and numpy into it) first when it does not exist."""
    if Path(sys.prefix).resolve() == VENV.resolve():
        return
    py = VENV / "bin" / "python3"
    if not py.exists():
        try:
            subprocess.check_call([sys.executable, "-m", "venv", str(VENV)])
        except subprocess.CalledProcessError:
            if os.geteuid() != 0:
                sys.exit("error: python3 -m venv failed: install python3-venv (apt-get install python3-venv)")
            shutil.rmtree(VENV, ignore_errors=True)
            subprocess.check_call(["apt-get", "install", "-y", "-qq", "python3-venv"])
            subprocess.check_call([sys.executable, "-m", "venv", str(VENV)])
        print(f"installing opencv-contrib-python-headless and numpy into {VENV}", file=sys.stderr)
        subprocess.check_call([str(py), "-m", "pip", "install", "-q",
                               "opencv-contrib-python-headless", "numpy"])
    os.execv(str(py), [str(py), str(Path(__file__).resolve()), *sys.argv[1:]])


def ensure_deps():
    try:
        import cv2  # noqa: F401
        import numpy  # noqa: F401
        if hasattr(cv2, "createThinPlateSplineShapeTransformer"):
            return
    except ImportError:
        pass
    print("installing opencv-contrib-python-headless and numpy from PyPI", file=sys.stderr)
    subprocess.check_call([sys.executable, "-m", "pip", "install", "-q",
                           "opencv-contrib-python-headless", "numpy"])


def cargo(*args):
    cmd = ["cargo", *args]
    if os.path.exists("/work/build.lock") and shutil.which("flock"):
        cmd = ["flock", "/work/build.lock", *cmd]
    subprocess.check_call(cmd, cwd=ROOT)


def f_measure(tp, fp, fn):
    d = 2 * tp + fp + fn
    return 1.0 if d == 0 else 2 * tp / d


def largest_component(cv2, np, fg):
    """MOG2's mask with a clean-up like ours: 3x3 open + close, largest component,
    holes filled (not timed: it only helps MOG2's F)."""
    k = np.ones((3, 3), np.uint8)
    m = cv2.morphologyEx(fg, cv2.MORPH_OPEN, k)
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, k)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    if n <= 1:
        return np.zeros_like(fg)
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[best, cv2.CC_STAT_AREA] < 0.002 * fg.size:
        return np.zeros_like(fg)
    out = np.where(lab == best, 255, 0).astype(np.uint8)
    cs, _ = cv2.findContours(out, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(out, cs, -1, 255, thickness=cv2.FILLED)
    return out


def mog2_on(cv2, np, clip, truth_dir, learn):
    cap = cv2.VideoCapture(str(clip))
    mog = cv2.createBackgroundSubtractorMOG2()  # history 500, varThreshold 16, shadows on
    times, raw, clean = [], [0, 0, 0], [0, 0, 0]
    i = 0
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        t0 = time.perf_counter()
        fg = mog.apply(frame)
        dt = time.perf_counter() - t0
        if i >= learn:
            times.append(dt * 1e3)
            truth = cv2.imread(str(truth_dir / f"{i:05d}.png"), cv2.IMREAD_GRAYSCALE) >= 128
            for acc, m in ((raw, fg == 255), (clean, largest_component(cv2, np, np.where(fg == 255, 255, 0).astype(np.uint8)) == 255)):
                acc[0] += int(np.count_nonzero(m & truth))
                acc[1] += int(np.count_nonzero(m & ~truth))
                acc[2] += int(np.count_nonzero(~m & truth))
        i += 1
    return i, times, f_measure(*raw), f_measure(*clean)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clips", default="dance,wave,still,exposure")
    ap.add_argument("--frames", type=int, default=None, help="override each clip's length")
    ap.add_argument("--warp-reps", type=int, default=200)
    ap.add_argument("--tps-reps", type=int, default=10)
    ap.add_argument("--no-build", action="store_true")
    a = ap.parse_args()
    in_venv()
    ensure_deps()
    import cv2
    import numpy as np
    cv2.setNumThreads(1)
    if not a.no_build:
        cargo("build", "--release", "--quiet", "--bin", "dtm-scenes")
    scenes = ROOT / "target/release/dtm-scenes"
    work = ROOT / "target/compare-opencv"
    work.mkdir(parents=True, exist_ok=True)
    frames = ["--frames", str(a.frames)] if a.frames else []
    print(f"OpenCV {cv2.__version__}, cv2.setNumThreads(1); ours single-threaded; 640x480")
    print()
    print(f"{'clip':10} {'MOG2 ms':>8} {'ours ms':>8} {'ratio':>6} {'F MOG2':>7} {'F MOG2+cl':>9} {'F ours raw':>10} {'F ours':>7}")
    results = []
    for name in a.clips.split(","):
        clip = work / f"{name}.mkv"
        truth = work / f"{name}-truth"
        shutil.rmtree(truth, ignore_errors=True)
        subprocess.check_call([scenes, "render", "--clip", name, "--output", str(clip),
                               "--truth", str(truth / "%05d.png"), *frames])
        ours = json.loads(subprocess.check_output([scenes, "time-background", "--clip", name, *frames]))
        n, t, f_mog, f_mog_clean = mog2_on(cv2, np, clip, truth, ours["learn_frames"])
        if n != ours["frames"]:
            sys.exit(f"error: OpenCV read {n} frames of {clip}, expected {ours['frames']}")
        mog_ms = sum(t) / len(t)
        ratio = mog_ms / ours["ms_mean"]
        results.append(dict(clip=name, mog2_ms=mog_ms, ours_ms=ours["ms_mean"], ratio=ratio,
                            f_mog2=f_mog, f_mog2_cleanup=f_mog_clean, f_ours_raw=ours["f_raw"],
                            f_ours=ours["f_silhouette"]))
        print(f"{name:10} {mog_ms:8.2f} {ours['ms_mean']:8.2f} {ratio:6.2f} {f_mog:7.4f} {f_mog_clean:9.4f} {ours['f_raw']:10.4f} {ours['f_silhouette']:7.4f}")
    print("(ms = mean per frame after the 30 learning frames; ratio = MOG2 time / ours;")
    print(" F MOG2+cl = MOG2's mask after the same kind of clean-up as ours, untimed)")

    # Warp.
    pts_file = work / "warp-points.json"
    ours_w = json.loads(subprocess.check_output([scenes, "time-warp", "--reps", str(a.warp_reps),
                                                 "--points", str(pts_file)]))
    pts = json.loads(pts_file.read_text())
    w, h = pts["width"], pts["height"]
    y, x = np.mgrid[0:h, 0:w]
    still = np.dstack([(x ^ y) & 255, (x * 3) & 255, (y * 5) & 255, np.full_like(x, 255)]).astype(np.uint8)
    # remap: the resampling alone with a precomputed float map (bilinear, RGBA).
    mx = (x + 7.3 + 4 * np.sin(y / 40.0)).astype(np.float32)
    my = (y + 3.1).astype(np.float32)
    ts = []
    for _ in range(a.warp_reps):
        t0 = time.perf_counter()
        cv2.remap(still, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        ts.append((time.perf_counter() - t0) * 1e3)
    remap_ms = sorted(ts)[len(ts) // 2]
    dst = np.array(pts["dst"], np.float32).reshape(1, -1, 2)
    src = np.array(pts["src"], np.float32).reshape(1, -1, 2)
    matches = [cv2.DMatch(i, i, 0) for i in range(dst.shape[1])]
    ts = []
    for _ in range(a.tps_reps):
        t0 = time.perf_counter()
        tps = cv2.createThinPlateSplineShapeTransformer()
        tps.estimateTransformation(dst, src, matches)
        tps.warpImage(still)
        ts.append((time.perf_counter() - t0) * 1e3)
    tps_ms = sorted(ts)[len(ts) // 2]
    print()
    print(f"warp 640x480 RGBA, {pts['dtm_vertices']} DTM vertices, {dst.shape[1]} control points with anchors (median ms):")
    print(f"  ours ({ours_w['method']}: fit + grid + sampling) {ours_w['ms_median']:8.2f}")
    print(f"  cv2.remap (resampling only, lower bound)   {remap_ms:8.2f}   ours / remap = {ours_w['ms_median'] / remap_ms:.2f}")
    print(f"  cv2 TPS estimateTransformation+warpImage    {tps_ms:8.2f}   warpImage / ours = {tps_ms / ours_w['ms_median']:.0f}x")
    ok = all(r["ratio"] >= 3.0 and r["f_ours"] > max(r["f_mog2"], r["f_mog2_cleanup"]) for r in results)
    print()
    print("target (ours >= 3x faster than MOG2 with a higher F on every clip):", "met" if ok else "NOT met")
    (work / "results.json").write_text(json.dumps(dict(background=results, warp=dict(
        ours_ms=ours_w["ms_median"], remap_ms=remap_ms, tps_ms=tps_ms)), indent=1))


if __name__ == "__main__":
    main()
