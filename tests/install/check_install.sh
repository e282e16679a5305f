#!/usr/bin/env bash
# The installed package as a user meets it (docs/development.md, "Installing"): `cmake --install` of a build into
# a fresh prefix, examples/cpp configured and built against that prefix alone, and the example's stream_scene run
# on a small synthetic scene, its grids and waypoints compared with `sparseworld infer` on the same checkpoint.
# Usage: check_install.sh BUILD_DIR SOURCE_DIR PYTHON
set -euo pipefail
BUILD="$1"; SRC="$2"; PY="$3"
T="$(mktemp -d)"
trap 'rm -rf "$T"' EXIT
fail() { echo "check_install: $*" >&2; exit 1; }

cmake --install "$BUILD" --prefix "$T/prefix" > "$T/install.log" || { cat "$T/install.log"; fail "cmake --install failed"; }
P="$T/prefix"
[ -x "$P/bin/sparseworld" ] || fail "no bin/sparseworld in the prefix"
[ -f "$P/lib/cmake/SparseWorld/SparseWorldConfig.cmake" ] || fail "no CMake package in the prefix"
[ -f "$P/include/sparseworld/deploy/scene_stream.h" ] || fail "no headers in the prefix"
[ ! -e "$P/include/sparseworld/cli" ] || fail "the CLI's sources were installed as headers"
ls "$P"/lib/libsw_*.a > /dev/null || fail "no libraries in the prefix"

# the example sees the package through CMAKE_PREFIX_PATH only (LibTorch from its usual place)
GEN=(); command -v ninja > /dev/null && GEN=(-G Ninja)
# unoptimised (-O0, no -g): the example is a few lines around the installed libraries, which carry the work
cmake -S "$SRC/examples/cpp" -B "$T/ex" "${GEN[@]}" -DCMAKE_BUILD_TYPE=None -DCMAKE_PREFIX_PATH="$P" \
  ${SW_EXAMPLE_CMAKE_ARGS:-} > "$T/configure.log" 2>&1 || { cat "$T/configure.log"; fail "examples/cpp does not configure"; }
grep -q "SparseWorld package not found" "$T/configure.log" && { cat "$T/configure.log"; fail "find_package(SparseWorld) failed"; }
cmake --build "$T/ex" --target stream_scene > "$T/build.log" 2>&1 || { tail -40 "$T/build.log"; fail "examples/cpp does not build"; }  # run_exported: test_deploy
[ -x "$T/ex/stream_scene" ] || fail "stream_scene was not built"

# one scene of 13 key frames, a one-step checkpoint, then the example and `sparseworld infer` on it
SW="$P/bin/sparseworld"
"$SW" synth --out "$T/w" --scenes 1 --samples-per-scene 13 --seed 3 --val-scenes 0 --no-semantic-maps --threads 1 \
  > "$T/synth.log" 2>&1 || { cat "$T/synth.log"; fail "synth failed"; }
CFG="$SRC/configs/tiny.yaml"
SETS=(data.dataroot="$T/w" data.num_workers=0)
"$SW" train -c "$CFG" --set "${SETS[0]}" --set "${SETS[1]}" --set work_dir="$T/run" --set train.epochs=1 \
  --set train.max_iters_per_epoch=1 --device cpu > "$T/train.log" 2>&1 \
  || { tail -20 "$T/train.log"; fail "training failed"; }
CK="$T/run/checkpoints/epoch_1.pt"
"$T/ex/stream_scene" "$CFG" "$CK" scene-0001 "${SETS[@]}" > "$T/example.txt" || fail "stream_scene failed"
"$SW" infer -c "$CFG" --set "${SETS[0]}" --set "${SETS[1]}" -k "$CK" --scene scene-0001 -o "$T/infer" --device cpu \
  > "$T/infer.log" 2>&1 || { tail -20 "$T/infer.log"; fail "sparseworld infer failed"; }
"$PY" - "$T/example.txt" "$T/infer" <<'PYEOF'
import json, os, sys
import numpy as np
lines = open(sys.argv[1]).read().split("\n")
assert lines[0] == "scene scene-0001: 13 key frames", lines[0]
rows = [l.split() for l in lines[1:] if l]
assert len(rows) == 13, rows
traj = json.load(open(os.path.join(sys.argv[2], "trajectories.json")))["trajectories"]
last = max(int(k) for k in os.listdir(os.path.join(sys.argv[2], "predictions")))
for r in rows:
    tok, occ0, occl, wx, wy = r[0], int(r[2]), int(r[4]), float(r[6]), float(r[7])
    g0 = np.load(os.path.join(sys.argv[2], "predictions", "0", tok + ".npz"))["semantics"]
    gl = np.load(os.path.join(sys.argv[2], "predictions", str(last), tok + ".npz"))["semantics"]
    assert occ0 == int((g0 != 17).sum()), (tok, occ0, int((g0 != 17).sum()))
    assert occl == int((gl != 17).sum()), (tok, occl, int((gl != 17).sum()))
    w = traj[tok][-1]
    assert abs(w[0] - wx) < 2e-3 and abs(w[1] - wy) < 2e-3, (tok, w, wx, wy)
print("check_install: the installed package builds examples/cpp; stream_scene equals sparseworld infer on",
      len(rows), "key frames")
PYEOF
