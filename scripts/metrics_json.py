"""Reads the metrics.json that `sparseworld eval` writes, in one set of units whatever version wrote it.

Current files carry a top-level "units" object naming the unit of every key of "metrics" (scores and shares in
percent, L2 in metres, ...). Files written before it hold the scores and shares as fractions: they are recognised
by the missing "units" and converted, so that every caller sees percent. Standard library only; imported by
paper_tables.py, ablation_tables.py and sweep_table.py (same folder).
"""
import json


def unit_of(key):
    """The unit of a metric key in metrics.json (the rule of eval_metric_unit in src/train/evaluator.cpp)."""
    if key.startswith("plan/l2_"):
        return "m"
    if key.startswith("occupied_voxels/"):
        return "voxels per sample"
    if key == "diagnostics/point_class/classes_present":
        return "count"
    if key == "diagnostics/blank_cameras/score_change":
        return "probability"
    return "percent"


def normalise(doc):
    """`doc` (a parsed metrics.json) with "metrics" in the current units and "units" filled; the input is not
    modified. Returns None when doc has no "metrics" object."""
    s = doc.get("metrics")
    if not isinstance(s, dict):
        return None
    out = dict(doc)
    units = doc.get("units")
    if isinstance(units, dict):
        metrics, named = {}, {}
        for k, v in s.items():
            u = units.get(k, unit_of(k))
            if u == "fraction" and v is not None:  # a share written as a fraction: the callers expect percent
                v, u = v * 100.0, "percent"
            metrics[k], named[k] = v, u
        out["metrics"], out["units"] = metrics, named
        return out
    # a file without "units": scores and shares are fractions
    out["metrics"] = {k: (v * 100.0 if v is not None and unit_of(k) == "percent" else v) for k, v in s.items()}
    out["units"] = {k: unit_of(k) for k in s}
    out["converted_from_fractions"] = True
    return out


def load(path):
    """Parse `path` and normalise it. Raises OSError / json.JSONDecodeError; returns None when the file has no
    "metrics" object (not an output of `sparseworld eval`)."""
    with open(path) as f:
        return normalise(json.load(f))


def load_or_exit(path, prog):
    """load(path), or exit with a message naming `prog` and the file when it cannot be read or is not an output of
    `sparseworld eval`."""
    import sys
    try:
        m = load(path)
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"{prog}: {path}: {e}")
    if m is None:
        sys.exit(f"{prog}: {path} has no 'metrics' object (not written by `sparseworld eval`?)")
    return m
