#!/usr/bin/env python3
"""Writes the paper's ablation tables from the runs of scripts/ablate.sh (DIR/<name>/eval/metrics.json, with or
without the "units" record: older files hold fractions, see metrics_json.py).
Standard library only. Usage: scripts/ablation_tables.py DIR [--out FILE.md]"""
import argparse
import math
import os
import sys

import metrics_json

TABLES = [
    ("Model components (paper Table 3 layout)",
     [("full", "SparseWorld (all components)"), ("no_adaptive_scaling", "w/o Adaptive Scaling"),
      ("no_temporal_mask", "w/o temporal mask"), ("no_pe_4d", "w/o 4D PE in SCF"),
      ("no_state_condition", "w/o state condition in SCF")], "occ"),
    ("Ego state and cross-attention (paper Table 4 layout)",
     [("full", "ego state + spatial cross-attention"), ("no_ego_state", "no ego-state input"),
      ("plain_cross_attn", "plain cross-attention")], "plan"),
    ("Training strategy (paper Table 5 layout)",
     [("full", "Temporal-Aware Self-Scheduling"), ("sched_none", "no temporal difference"),
      ("sched_manual", "manually specified")], "occ"),
    ("Variants", [("full", "reference refine schedule"), ("refine_72pts", "-72pts refine schedule")], "occ"),
]


def fmt(v):
    """mIoU / IoU / collisions in percent, L2 in m: all printed with 2 decimals."""
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.2f}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--out")
    a = ap.parse_args()
    runs = {}
    for name in sorted(os.listdir(a.dir)):
        p = os.path.join(a.dir, name, "eval", "metrics.json")
        if os.path.isfile(p):
            m = metrics_json.load_or_exit(p, "ablation_tables.py")
            runs[name] = m
    if not runs:
        sys.exit(f"ablation_tables.py: no {a.dir}/<name>/eval/metrics.json found")
    timings = {}
    tp = os.path.join(a.dir, "timings.csv")
    if os.path.isfile(tp):
        for line in open(tp):
            n, tr, ev = line.strip().split(",")
            timings[n] = (int(tr), int(ev))
    any_run = next(iter(runs.values()))
    out = [f"Protocol: {any_run.get('protocol')}; split {any_run.get('split')}.", ""]
    for title, rows, kind in TABLES:
        rows = [r for r in rows if r[0] in runs]
        if len(rows) < 2:
            continue
        out += [f"### {title}", ""]
        if kind == "occ":
            out.append("| run | mIoU 0s | mIoU 1s | mIoU 2s | mIoU 3s | mIoU avg | IoU 0s | IoU 1s | IoU 2s | IoU 3s | IoU avg |")
            out.append("|---|" + "---|" * 10)
            for name, label in rows:
                s = runs[name]["metrics"]
                cells = [fmt(s.get(f"{m}/{h}")) for m in ("miou", "iou") for h in ("0s", "1s", "2s", "3s", "avg")]
                out.append(f"| {label} (`{name}`) | " + " | ".join(cells) + " |")
        else:
            out.append("| run | mIoU avg | IoU avg | L2 1s | L2 2s | L2 3s | L2 avg | Col 1s | Col 2s | Col 3s | Col avg |")
            out.append("|---|" + "---|" * 10)
            for name, label in rows:
                s = runs[name]["metrics"]
                l2 = [s.get(f"plan/l2_stp3/{h}") for h in ("1s", "2s", "3s")]
                col = [s.get(f"plan/col_stp3/{h}") for h in ("1s", "2s", "3s")]
                avg = lambda xs: sum(xs) / 3 if all(x is not None for x in xs) else None
                cells = [fmt(s.get("miou/avg")), fmt(s.get("iou/avg"))] + [fmt(x) for x in l2 + [avg(l2)]] + \
                        [fmt(x) for x in col + [avg(col)]]
                out.append(f"| {label} (`{name}`) | " + " | ".join(cells) + " |")
        out.append("")
    if timings:
        out += ["Wall time per run (train / eval, s): " +
                ", ".join(f"{n} {t[0]}/{t[1]}" for n, t in sorted(timings.items())), ""]
    out.append("mIoU/IoU in %, L2 in m (ST-P3 protocol, average up to T), collision in % (obj_box_col, ST-P3).")
    text = "\n".join(out) + "\n"
    if a.out:
        with open(a.out, "w") as f:
            f.write(text)
    sys.stdout.write(text)


if __name__ == "__main__":
    main()
