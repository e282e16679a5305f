#!/usr/bin/env python3
"""Convert the authors' SparseWorld checkpoint (.pth with a 'state_dict') into a file LibTorch C++ reads.

The output is a plain {name: tensor} dict written with torch.save's zip serialisation, which C++ reads with
torch::pickle_load (see src/models/reference_names.h: read_reference_state_file). Names stay the reference
names (reference-state-dict.tsv); `sparseworld import --in OUT --out CKPT` maps them onto our model.

usage: convert_reference_checkpoint.py IN.pth OUT.pt
Needs Python with torch (Debian's /usr/bin/python3 has torch 1.13). mmcv is NOT needed: the checkpoint's
'meta' entry may hold mmcv objects, so it is loaded with a permissive unpickler and only 'state_dict' is kept.
"""
import argparse
import collections
import pickle
import sys

import torch


class _Stub:
    """Stands in for any class the checkpoint's metadata references but this environment lacks."""

    def __init__(self, *args, **kwargs):
        pass

    def __setstate__(self, state):
        pass


class _PermissiveUnpickler(pickle.Unpickler):
    def find_class(self, module, name):
        try:
            return super().find_class(module, name)
        except (ImportError, AttributeError):
            return _Stub


class _PermissivePickle:
    Unpickler = _PermissiveUnpickler
    load = pickle.load
    __name__ = "permissive_pickle"


def load_state_dict(path):
    try:
        ckpt = torch.load(path, map_location="cpu")
    except (ImportError, AttributeError, ModuleNotFoundError):
        ckpt = torch.load(path, map_location="cpu", pickle_module=_PermissivePickle)
    if isinstance(ckpt, dict) and "state_dict" in ckpt:
        ckpt = ckpt["state_dict"]
    if not isinstance(ckpt, dict):
        raise SystemExit(f"{path}: expected a dict with 'state_dict' (or a state dict), got {type(ckpt).__name__}")
    out = collections.OrderedDict()
    skipped = []
    for name, value in ckpt.items():
        if not isinstance(value, torch.Tensor):
            skipped.append(name)
            continue
        if name.startswith("module."):  # (MM)DistributedDataParallel wrapper
            name = name[len("module."):]
        out[name] = value.detach().cpu().contiguous()
    return out, skipped


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("input", help="reference checkpoint (.pth)")
    ap.add_argument("output", help="converted file for `sparseworld import --in`")
    args = ap.parse_args(argv)
    state, skipped = load_state_dict(args.input)
    if not state:
        raise SystemExit(f"{args.input}: no tensors found")
    # plain dict (not OrderedDict) of tensors: what torch::pickle_load reads back as a GenericDict
    torch.save(dict(state), args.output, _use_new_zipfile_serialization=True)
    n_el = sum(t.numel() for t in state.values())
    print(f"{args.input}: wrote {len(state)} tensors ({n_el} elements) to {args.output}"
          + (f"; skipped {len(skipped)} non-tensor entries: {', '.join(skipped[:5])}" if skipped else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
