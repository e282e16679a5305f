#!/usr/bin/env python3
"""Tabulates the runs of scripts/sweep.sh (DIR/sweep.txt, DIR/<name>/seed<S>/full/eval/metrics.json): per run and
seed the forecast mIoU against the copy-the-current-frame baseline, IoU, kept occupancy and planning L2, and the
mean over seeds. Reads metrics.json files with and without the "units" record (older ones hold fractions; see
metrics_json.py). Standard library only. Usage: scripts/sweep_table.py DIR [--out FILE.md]"""
import argparse
import math
import os
import re
import sys

import metrics_json

COLS = [("mIoU 0s", "miou/0s"), ("mIoU 1s", "miou/1s"), ("copy 1s", "baseline_copy/miou/1s"),
        ("1s - copy", None), ("mIoU 2s", "miou/2s"), ("mIoU 3s", "miou/3s"), ("mIoU avg", "miou/avg"),
        ("IoU 0s", "iou/0s"), ("IoU 1s", "iou/1s"), ("copy IoU 1s", "baseline_copy/iou/1s"),
        ("pred vox 1s", "occupied_voxels/pred/1s"), ("L2 avg", None)]


def values(m):
    s = m["metrics"]  # percent, L2 in m, voxels per sample
    out = []
    for _, key in COLS:
        out.append(s.get(key) if key else None)
    out[3] = s["miou/1s"] - s["baseline_copy/miou/1s"]
    l2 = [s.get(f"plan/l2_stp3/{h}s") for h in (1, 2, 3)]
    out[-1] = sum(l2) / 3 if all(v is not None for v in l2) else None
    return out


def fmt(v, col):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    if col.startswith("pred vox"):
        return f"{v / 1000:.1f}k"
    if col.startswith("L2"):
        return f"{v:.2f}"
    return f"{v:+.2f}" if col == "1s - copy" else f"{v:.2f}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--out")
    a = ap.parse_args()
    spec = os.path.join(a.dir, "sweep.txt")
    order, sets = [], {}
    if os.path.isfile(spec):
        for line in open(spec):
            parts = line.split("#", 1)[0].split()
            if parts:
                order.append(parts[0])
                sets[parts[0]] = " ".join(parts[1:])
    else:
        order = sorted(d for d in os.listdir(a.dir) if os.path.isdir(os.path.join(a.dir, d)))
    lines = ["| run | seed | " + " | ".join(c for c, _ in COLS) + " |", "|---|---|" + "---:|" * len(COLS)]
    found = 0
    for name in order:
        d = os.path.join(a.dir, name)
        if not os.path.isdir(d):
            continue
        rows = []
        for sd in sorted(os.listdir(d), key=lambda x: int(re.sub(r"\D", "", x) or 0)):
            p = os.path.join(d, sd, "full", "eval", "metrics.json")
            if os.path.isfile(p):
                m = metrics_json.load_or_exit(p, "sweep_table.py")
                rows.append((sd.replace("seed", ""), values(m)))
        for seed, v in rows:
            lines.append(f"| `{name}` | {seed} | " + " | ".join(fmt(x, c) for x, (c, _) in zip(v, COLS)) + " |")
        if len(rows) > 1:
            mean = [None if any(r[1][i] is None for r in rows) else sum(r[1][i] for r in rows) / len(rows)
                    for i in range(len(COLS))]
            lines.append(f"| **`{name}` mean** | {len(rows)} | " +
                         " | ".join(fmt(x, c) for x, (c, _) in zip(mean, COLS)) + " |")
        found += len(rows)
    if not found:
        sys.exit(f"sweep_table.py: no finished run under {a.dir}")
    legend = ["", "Runs (overrides on top of the base config):", ""]
    legend += [f"- `{n}`: {sets.get(n) or '(none)'}" for n in order]
    legend += ["", "mIoU / IoU in %, `1s - copy` in percentage points, pred vox = predicted occupied voxels per sample "
               "at 1 s, L2 avg in m (ST-P3, mean of 1/2/3 s)."]
    text = "\n".join(lines + legend) + "\n"
    if a.out:
        with open(a.out, "w") as f:
            f.write(text)
    print(text, end="")


if __name__ == "__main__":
    main()
