#!/usr/bin/env bash
# Deployment check (docs/deploy.md §5), e.g. on the GPU machine with PyTorch 2.11:
#   scripts/deploy_check.sh [BUILD_DIR=build] [PYTHON=python3] [DEVICE=auto]
# 1. test_deploy (Export.CudaModuleMatchesCpu runs when CUDA is there; the Python tests use the SW_PYTHON the
#    build was configured with: configure with -DSW_PYTHON=$(which python3) to test that PyTorch);
# 2. a 1-scene synthetic set and a 1-iteration tiny checkpoint;
# 3. `export --verify --bench` on DEVICE (+ CPU), the Python check of both modules with PYTHON, the Python example;
# 4. scripts/export_onnx.py (reports the blocking operator if any);
# 5. `infer` with and without the frame cache (mean latencies printed at the end of each run).
set -uo pipefail
B=${1:-build}
PY=${2:-python3}
DEV=${3:-auto}
SW="$B/sparseworld"
W=${SW_DEPLOY_WORK:-$(mktemp -d /tmp/sw_deploy_check.XXXXXX)}
if [ "$DEV" = auto ]; then
  DEV=$("$PY" -c 'import torch; print("cuda" if torch.cuda.is_available() else "cpu")' 2>/dev/null || echo cpu)
fi
CFG=(--config configs/tiny.yaml --set data.dataroot="$W/synth" --set data.version=v1.0-synth
     --set data.train_split=all --set data.val_split=all --set data.cache_index=false)
step() { echo; echo "== $*"; }
fail=0

step "test_deploy"
"$B/tests/test_deploy" || fail=1

step "synthetic scene + 1-iteration checkpoint in $W"
"$SW" synth --overwrite --out "$W/synth" --scenes 1 --samples-per-scene 16 --image-size 352x198 --seed 3 --val-scenes 0 || exit 1
"$SW" train "${CFG[@]}" --set work_dir="$W/run" --set train.epochs=1 --set train.max_iters_per_epoch=1 \
  --set train.eval_interval=0 --no-progress 2>&1 | tail -3 || exit 1
CK="$W/run/checkpoints/latest.pt"
echo "checkpoint $CK"

for d in $( [ "$DEV" = cpu ] && echo cpu || echo "$DEV cpu" ); do
  step "export on $d"
  time "$SW" export "${CFG[@]}" --checkpoint "$CK" --out "$W/model_$d.pt" --device "$d" \
    --verify --bench 5 --save-io "$W/io_$d.pt" || fail=1
  step "Python ($PY) loads the $d module"
  "$PY" tests/python/check_exported.py "$W/model_$d.pt" "$W/io_$d.pt" --device "$d" || fail=1
  "$PY" examples/python/run_exported.py "$W/model_$d.pt" "$d" || fail=1
done

step "ONNX"
"$PY" scripts/export_onnx.py "$W/model_cpu.pt" "$W/model.onnx" --opset 17 --check
"$PY" scripts/export_onnx.py "$W/model_cpu.pt" "$W/model.onnx" --opset 18 --check

SCENE=$("$PY" -c "import json; print(json.load(open('$W/synth/v1.0-synth/scene.json'))[0]['name'])")
for mode in "" --no-cache; do
  step "infer $mode on $DEV"
  "$SW" infer "${CFG[@]}" --checkpoint "$CK" --dataroot "$W/synth" --scene "$SCENE" --out "$W/infer$mode" \
    --device "$DEV" $mode 2>&1 | tail -2 || fail=1
done
echo
echo "deploy check: $([ $fail = 0 ] && echo all passed || echo FAILURES above); files in $W"
exit $fail
