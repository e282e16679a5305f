#!/usr/bin/env python3
"""Side-by-side timing of the voxelisation's morphological closing (docs/model.md §9): the reference's two
max_pool3d calls on a (1, C, X, Y, Z) permute vs the separable in-place 1-D filters of
src/eval/voxelize.cpp (close_and_restore), the same ATen kernels LibTorch runs. Checks both give equal tensors.

Usage: scripts/bench_closing.py [--threads 1] [--repeats 3] [--device cpu|cuda]
"""
import argparse
import platform
import time

import torch


def closing_maxpool(occ):
    vol = occ.permute(3, 0, 1, 2).unsqueeze(0)
    dil = torch.nn.functional.max_pool3d(vol, 3, 1, 1)
    ero = -torch.nn.functional.max_pool3d(-dil, 3, 1, 1)
    return ero.squeeze(0).permute(1, 2, 3, 0)


def box3(x, dim, op):
    n = x.size(dim)
    out = x.clone()
    if n < 2:
        return out
    hi, lo = out.narrow(dim, 1, n - 1), out.narrow(dim, 0, n - 1)
    op(hi, x.narrow(dim, 0, n - 1), out=hi)
    op(lo, x.narrow(dim, 1, n - 1), out=lo)
    return out


def closing_separable(occ):
    for d in range(3):
        occ = box3(occ, d, torch.maximum)
    for d in range(3):
        occ = box3(occ, d, torch.minimum)
    return occ


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--device", default="cpu")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    dev = torch.device(a.device)
    sync = torch.cuda.synchronize if dev.type == "cuda" else (lambda: None)
    name = torch.cuda.get_device_name(dev) if dev.type == "cuda" else platform.processor() or platform.machine()
    print(f"torch {torch.__version__}, device {dev} ({name}), {torch.get_num_threads()} threads, "
          f"volume 200 x 200 x 16 x 17 float32 (one Occ3D grid's class scores)")
    torch.manual_seed(0)
    occ = torch.rand(200, 200, 16, 17, device=dev)
    want = closing_maxpool(occ).contiguous()
    rows = []
    for label, fn in (("max_pool3d x 2 (reference)", closing_maxpool), ("separable 1-D, in place", closing_separable)):
        fn(occ)
        sync()
        t0 = time.perf_counter()
        for _ in range(a.repeats):
            got = fn(occ)
        sync()
        ms = 1e3 * (time.perf_counter() - t0) / a.repeats
        rows.append((label, ms, torch.equal(got.contiguous(), want)))
    base = rows[0][1]
    print("| closing | ms | speed-up | equal to reference |\n|---|---|---|---|")
    for label, ms, eq in rows:
        print(f"| {label} | {ms:.1f} | {base / ms:.2f}x | {eq} |")


if __name__ == "__main__":
    main()
