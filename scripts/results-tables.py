#!/usr/bin/env python3
"""Writes the scene zoo's tables of docs/RESULTS.md from `dtm-scenes eval --json` files.

Usage: scripts/results-tables.py DEV.json TEST.json [--write docs/RESULTS.md]

Prints the summary table (mean and worst of each half) and the per-scene table as
Markdown; with --write, replaces the text between the `<!-- zoo-tables:begin -->` and
`<!-- zoo-tables:end -->` lines of that file instead. scripts/eval.sh makes the JSON:
  scripts/eval.sh --split dev --json target/eval/dev.json
  scripts/eval.sh --split test --json target/eval/test.json
"""
import json
import sys

BEGIN, END = "<!-- zoo-tables:begin -->", "<!-- zoo-tables:end -->"


def load(path):
    with open(path) as f:
        return json.load(f)


def summary_rows(runs):
    rows = [
        "| half | IoU mean | IoU worst | PSNR mean | PSNR worst | still IoU mean "
        "| still dB mean | jitter mean | jitter worst |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for run in runs:
        for half, s in run["summary"].items():
            m, w = s["mean"], s["worst"]
            rows.append(
                f"| {half} ({s['scenes']}) | {m[0]:.3f} | {w[0]:.3f} | {m[2]:.2f} | {w[2]:.2f} "
                f"| {m[3]:.3f} | {m[4]:.2f} | {m[5]:.2f} | {w[5]:.2f} |"
            )
    return rows


def scene_rows(runs):
    rows = [
        "| scene | half | IoU | IoU min | PSNR dB | still IoU | still dB | jitter px | ms r+w "
        "| sil IoU | off px |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for run in runs:
        for s in run["scenes"]:
            rows.append(
                f"| {s['name']} | {s['split']} | {s['iou']:.3f} | {s['iou_min']:.3f} "
                f"| {s['psnr_db']:.2f} | {s['still_iou']:.3f} | {s['still_psnr_db']:.2f} "
                f"| {s['jitter_px']:.2f} | {s['retarget_warp_ms']:.1f} "
                f"| {s['silhouette_iou']:.3f} | {s['centroid_offset_px']:.1f} |"
            )
    return rows


def main(argv):
    if len(argv) not in (2, 4) or (len(argv) == 4 and argv[2] != "--write"):
        sys.exit("usage: scripts/results-tables.py DEV.json TEST.json [--write FILE]")
    runs = [load(argv[0]), load(argv[1])]
    w, h = runs[0]["size"]
    text = "\n".join(
        [f"{w}×{h}, the default config; written by `scripts/results-tables.py`.", ""]
        + summary_rows(runs)
        + [""]
        + scene_rows(runs)
    )
    if len(argv) == 2:
        print(text)
        return
    path = argv[3]
    with open(path) as f:
        doc = f.read()
    if BEGIN not in doc or END not in doc:
        sys.exit(f"error: {path} has no {BEGIN} … {END} block")
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    with open(path, "w") as f:
        f.write(f"{head}{BEGIN}\n{text}\n{END}{tail}")


if __name__ == "__main__":
    main(sys.argv[1:])
