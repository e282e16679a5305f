"""Check an exported SparseWorld TorchScript module from Python.

Usage: python3 check_exported.py MODEL.pt IO.pt [--device cpu|cuda]

IO.pt is a dict saved by the C++ side (torch::pickle_save) with the inputs images / ego2img / ego_state and the
eager C++ outputs occupancy / trajectory. Prints the comparison and exits 1 if the labels differ or the
trajectory differs by 1e-4 or more (on CUDA: more than 0.1 % of the labels or 1e-3 m).
"""
import argparse
import json
import sys

import torch


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model")
    ap.add_argument("io")
    ap.add_argument("--device", default="cpu")
    a = ap.parse_args()
    dev = torch.device(a.device)
    io = torch.load(a.io, weights_only=False)  # our own file (typed containers need the full unpickler on 2.6+)
    m = torch.jit.load(a.model, map_location=dev)
    m.eval()
    contract = json.loads(m.contract_json)
    names = [i["name"] for i in contract["inputs"]]
    with torch.no_grad():
        occ, traj = m(*[io[n].to(dev) for n in names])
    occ, traj = occ.cpu(), traj.cpu()
    diff_labels = int((occ != io["occupancy"]).sum())
    diff_traj = float((traj - io["trajectory"]).abs().max())
    print(f"torch {torch.__version__} device {a.device}: labels_differing {diff_labels} of {occ.numel()}, "
          f"trajectory max_abs_diff {diff_traj:.3g}")
    ok = diff_labels == 0 and diff_traj < 1e-4
    if dev.type == "cuda":
        ok = diff_labels <= occ.numel() * 1e-3 and diff_traj < 1e-3
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
