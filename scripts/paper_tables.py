#!/usr/bin/env python3
"""Prints the paper's Table 1 (4D occupancy forecasting) and Table 2 (planning) from a metrics.json written by
`sparseworld eval`, side by side with the published numbers (configs/paper/published_results.json) and the
difference. Reads metrics.json files with and without the "units" record (older ones hold fractions; see
metrics_json.py). Standard library only.

Usage: scripts/paper_tables.py METRICS_JSON [--published FILE] [--out FILE.md]
"""
import argparse
import json
import math
import os
import sys

import metrics_json

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HORIZONS = ["0s", "1s", "2s", "3s", "avg"]
PLAN_HORIZONS = ["1s", "2s", "3s", "avg"]


def fmt(v, digits=2):
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def diff(ours, paper, digits=2):
    if ours is None or paper is None or (isinstance(ours, float) and math.isnan(ours)):
        return "—"
    return f"{ours - paper:+.{digits}f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("metrics")
    ap.add_argument("--published", default=os.path.join(ROOT, "configs", "paper", "published_results.json"))
    ap.add_argument("--out")
    a = ap.parse_args()
    try:
        m = metrics_json.load(a.metrics)
        with open(a.published) as f:
            pub = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"paper_tables.py: {e}")
    if m is None:
        sys.exit(f"paper_tables.py: {a.metrics} has no 'metrics' object (not written by `sparseworld eval`?)")
    s = m["metrics"]  # mIoU / IoU / collisions in percent, L2 in m

    def ours(key):
        return s.get(key)

    lines = []
    lines.append(f"Checkpoint `{m.get('checkpoint')}`, config {m.get('config_hash')}, split {m.get('split')}, "
                 f"{m.get('num_samples')} samples.")
    lines.append("")
    t1 = pub["table1_forecast"]
    lines.append("### Table 1: 4D occupancy forecasting (ours vs paper)")
    lines.append("")
    lines.append(f"Ours: {m.get('protocol')}. Paper: {t1['protocol']}.")
    lines.append("")
    lines.append("| metric | " + " | ".join(HORIZONS) + " |")
    lines.append("|---|" + "---|" * len(HORIZONS))
    for metric in ("miou", "iou"):
        o = [ours(f"{metric}/{h}") for h in HORIZONS]
        p = [t1[metric].get(h) for h in HORIZONS]
        lines.append(f"| {metric} ours | " + " | ".join(fmt(v) for v in o) + " |")
        lines.append(f"| {metric} paper | " + " | ".join(fmt(v) for v in p) + " |")
        lines.append(f"| {metric} ours − paper | " + " | ".join(diff(x, y) for x, y in zip(o, p)) + " |")
    lines.append("")
    t2 = pub["table2_planning"]
    lines.append("### Table 2: planning (ours vs paper)")
    lines.append("")
    lines.append(f"Paper: {t2['protocol']}. Ours: both protocols (ST-P3 = average up to T, UniAD = value at T).")
    lines.append("")
    lines.append("| metric | " + " | ".join(PLAN_HORIZONS) + " |")
    lines.append("|---|" + "---|" * len(PLAN_HORIZONS))
    for metric, key, digits in (("L2 (m)", "l2", 2), ("collision (%)", "col", 2)):
        for proto in ("stp3", "uniad"):
            vals = [s.get(f"plan/{key}_{proto}/{h}") for h in PLAN_HORIZONS[:3]]
            finite = [v for v in vals if v is not None and not math.isnan(v)]
            vals.append(sum(finite) / len(finite) if len(finite) == 3 else None)
            lines.append(f"| {metric} ours {proto} | " + " | ".join(fmt(v, digits) for v in vals) + " |")
            if proto == "stp3":
                stp3 = vals
        p = [t2[key].get(h) for h in PLAN_HORIZONS]
        lines.append(f"| {metric} paper | " + " | ".join(fmt(v, digits) for v in p) + " |")
        lines.append(f"| {metric} ours stp3 − paper | " + " | ".join(diff(x, y, digits) for x, y in zip(stp3, p)) + " |")
    lines.append("")
    lines.append("Sources of the published numbers:")
    for t in (t1, t2):
        for k, v in t.get("source", {}).items():
            lines.append(f"- `{k}`: {v}")
    text = "\n".join(lines) + "\n"
    if a.out:
        with open(a.out, "w") as f:
            f.write(text)
    sys.stdout.write(text)


if __name__ == "__main__":
    main()
