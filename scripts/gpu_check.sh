#!/usr/bin/env bash
# One GPU-machine call: build against the wheel's LibTorch, run the suite, the benchmarks and the deployment check,
# in stages; everything is logged under $OUT (the device tool's output folder) or ./gpu_out.
# Usage (device machine, repository root, .deps/offline carried):
#   scripts/gpu_check.sh [--stages build,tests,bench,deploy,ablate,sweep,loader] [--only test_A,test_B] [--deadline SECONDS]
#   build:  scripts/build_gpu.sh into build-gpu (incremental on a warm machine)
#   tests:  every test binary (or the --only ones), with a backtrace summary on a crash
#   bench:  bench --mode infer and --mode train on the paper config (side by side variants, card rates);
#           SW_BENCH_MODES="infer" for one of them
#   deploy: scripts/deploy_check.sh (export on CUDA + CPU, Python torch.jit.load, ONNX, infer)
#   ablate: synthetic world (as scripts/demo.sh) + scripts/ablate.sh --device cuda (SW_ABLATE_JOBS runs at once,
#           default 4); resumable: a later call on the warm machine continues; metrics and logs copied to $OUT/ablate
#   sweep:  the same world and backbone pretraining + scripts/sweep.sh SW_SWEEP (default scripts/sweeps/forecast.txt) for SW_SWEEP_SEEDS
#           (default 17,2), SW_SWEEP_JOBS at once (default 6); resumable; table and metrics copied to $OUT/sweep
#   profile: bench --mode train --profile (LibTorch's profiler), finetune, batch 2, SW_PROFILE_VARIANT (fast/bf16):
#           per-kernel and per-operator tables in $OUT/profile_train
#   profile_infer: bench --mode infer --profile, SW_PROFILE_INFER_VARIANT (fast/streaming,fast/streaming+graph)
#   SW_BENCH_MODES may name infer-novox: the inference benchmark without the 7 voxelisations (network only),
#   and train-b2: the training benchmark at batch 2 (fast/fp32, fast/bf16, fast/bf16/brute-nn, fast/bf16/per-tensor-adamw)
#   loader: a synthetic world at the paper's camera size (1600x900) + bench --mode loader with one worker per core
# --deadline: stop starting new steps after this many seconds (the device tool's per-call limit is 600 s).
set -uo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
OUT="${OUT:-$ROOT/gpu_out}"
mkdir -p "$OUT"
STAGES="build,tests"
ONLY=""
DEADLINE=570
while [ $# -gt 0 ]; do
  case "$1" in
    --stages) STAGES="$2"; shift ;;
    --only) ONLY="$2"; shift ;;
    --deadline) DEADLINE="$2"; shift ;;
    --bench) STAGES="$STAGES,bench" ;;  # old spelling
    *) echo "gpu_check.sh: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
START=$(date +%s)
has() { [[ ",$STAGES," == *",$1,"* ]]; }
left() { echo $(( DEADLINE - ($(date +%s) - START) )); }
export NCCL_NVLS_ENABLE=0
PY="$(command -v python3)"
B="$ROOT/build-gpu"
{
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv
  "$PY" -c 'import torch; print("torch", torch.__version__, "cuda", torch.version.cuda, "cudnn", torch.backends.cudnn.version())'
  echo "cores $(nproc); $(gcc --version | head -1); $(cmake --version | head -1); commit $(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo none)"
} 2>&1 | tee "$OUT/machine.txt"

if has build; then
  t0=$(date +%s)
  SW_JOBS="${SW_JOBS:-$(nproc)}" timeout "$(left)" bash "$ROOT/scripts/build_gpu.sh" --no-test --keep-going \
    --deps "${SW_DEPS:-$ROOT/.deps/offline}" > "$OUT/build.log" 2>&1
  echo "build: $(( $(date +%s) - t0 )) s; errors: $(grep -c 'error:' "$OUT/build.log")" | tee -a "$OUT/summary.txt"
  grep -E "error:|FAILED:" "$OUT/build.log" | head -20 | tee -a "$OUT/summary.txt"
fi

if has tests; then
  cd "$B" || exit 1
  for t in tests/test_*; do
    [ -x "$t" ] || continue
    [ -n "$ONLY" ] && [[ ",$ONLY," != *",$(basename "$t"),"* ]] && continue
    n=$(basename "$t")
    if [ "$(left)" -lt 20 ]; then echo "$n: not run (deadline)" | tee -a "$OUT/summary.txt"; continue; fi
    lim=$(left); [ "$lim" -gt 200 ] && lim=200
    s=$(date +%s)
    SW_BIN="$B/sparseworld" timeout "$lim" "$t" --gtest_brief=1 > "$OUT/$n.log" 2>&1
    rc=$?
    echo "$n: rc=$rc, $(( $(date +%s) - s )) s, $(grep -oE '^\[  SKIPPED \] [0-9]+' "$OUT/$n.log" | grep -oE '[0-9]+$' || echo 0) skipped; $(grep -E '^\[  (PASSED|FAILED)' "$OUT/$n.log" | tr '\n' ' ')" \
      | tee -a "$OUT/summary.txt"
    grep -E "^\[  FAILED  \] [A-Za-z]" "$OUT/$n.log" | head -10 | tee -a "$OUT/summary.txt"
    if [ $rc -ge 128 ] || grep -q "fatal signal" "$OUT/$n.log"; then
      grep -A30 "fatal signal" "$OUT/$n.log" | tee -a "$OUT/summary.txt"
    fi
  done
  cd "$ROOT"
fi

if has bench && [ -x "$B/sparseworld" ]; then
  for mode in ${SW_BENCH_MODES:-infer train}; do
    if [ "$(left)" -lt 60 ]; then echo "bench $mode: not run (deadline)" | tee -a "$OUT/summary.txt"; continue; fi
    extra=""; [ $mode = train ] && extra="--steps 8 --model-warmup 2"
    bmode=$mode; [ $mode = infer-novox ] && { bmode=infer; extra="--no-voxelize"; }
    [ $mode = train-b2 ] && { bmode=train; extra="--batch 2 --variants fast/fp32,fast/bf16,fast/bf16/brute-nn,fast/bf16/per-tensor-adamw --steps 4 --model-warmup 1"; }
    timeout "$(( $(left) - 10 ))" "$B/sparseworld" bench --mode $bmode --config "$ROOT/configs/sparseworld_r50_704x256.yaml" \
      --device cuda $extra > "$OUT/bench_$mode.json" 2> "$OUT/bench_$mode.txt"
    echo "bench $mode: rc=$?" | tee -a "$OUT/summary.txt"
    grep -A12 "^device" "$OUT/bench_$mode.txt" | tee -a "$OUT/summary.txt"
  done
fi

if has deploy && [ -x "$B/sparseworld" ]; then
  if [ "$(left)" -lt 60 ]; then echo "deploy: not run (deadline)" | tee -a "$OUT/summary.txt"; else
    SW_DEPLOY_WORK=/tmp/sw_deploy timeout "$(( $(left) - 5 ))" bash "$ROOT/scripts/deploy_check.sh" "$B" "$PY" cuda \
      > "$OUT/deploy_check.txt" 2>&1
    echo "deploy: rc=$?; $(tail -1 "$OUT/deploy_check.txt")" | tee -a "$OUT/summary.txt"
  fi
fi
if has loader && [ -x "$B/sparseworld" ]; then
  LD=/tmp/sw_synth_1600
  if [ ! -f "$LD/v1.0-synth/sample.json" ] && [ "$(left)" -gt 90 ]; then
    t0=$(date +%s)
    "$B/sparseworld" synth --overwrite --out "$LD" --scenes 3 --samples-per-scene 24 --image-size 1600x900 --val-scenes 0 --seed 3 \
      > "$OUT/synth_1600.log" 2>&1
    echo "synth 1600x900: rc=$?, $(( $(date +%s) - t0 )) s" | tee -a "$OUT/summary.txt"
  fi
  # the loader's baselines side by side: train-teams, the workers' OpenMP teams left at LibTorch's default;
  # train-scalar, the scalar resize passes; train-refgt, the GT point sets of the tensor implementation;
  # train-glibc, glibc's own malloc thresholds (SW_MALLOC_TUNING=default)
  for v in ${SW_LOADER_VARIANTS:-train train-glibc train-refgt train-teams train-scalar train test}; do
    if [ "$(left)" -lt 40 ]; then echo "bench loader $v: not run (deadline)" | tee -a "$OUT/summary.txt"; continue; fi
    extra=""; [ $v = test ] && extra="--test-transform"; [ $v = train-teams ] && extra="--worker-omp-teams"
    [ $v = train-scalar ] && extra="--scalar-resize"; [ $v = train-refgt ] && extra="--reference-gt"
    mt=""; [ $v = train-glibc ] && mt=default
    SW_MALLOC_TUNING=$mt timeout "$(( $(left) - 10 ))" "$B/sparseworld" bench --mode loader --config "$ROOT/configs/sparseworld_r50_704x256.yaml" \
      --set "data.dataroot=$LD" --set data.version=v1.0-synth --set "data.source_size=[900,1600]" --workers "$(nproc)" \
      --samples 64 --warmup "$(nproc)" --extrapolate-cores "$(nproc)" $extra > "$OUT/bench_loader_$v.json" 2> "$OUT/bench_loader_$v.txt"
    echo "bench loader $v: rc=$?; $(grep -oE '"(samples_per_second|samples_per_cpu_second|photometric_ms_per_image|decode_resize_ms_per_image_(scalar|vector)|gt_points_ms_per_sample(_reference)?|occ_read_ms_per_sample|malloc_tuning|load_average_1m)": [0-9a-z.+-]+' "$OUT/bench_loader_$v.json" | tr '\n' ' ')" \
      | tee -a "$OUT/summary.txt"
  done
fi
# profile / profile_infer: LibTorch's own profiler (bench --profile; the GPU image has no nsys): per-kernel and
# per-operator tables of a few iterations per variant, copied to $OUT/profile_{train,infer}/*.md (the Chrome
# traces stay in /tmp: they are large)
profile_stage() {  # name, minimum seconds left, bench arguments...
  local name=$1 need=$2; shift 2
  if [ "$(left)" -lt "$need" ]; then echo "$name: not run (deadline)" | tee -a "$OUT/summary.txt"; return; fi
  rm -rf "/tmp/sw_$name"; mkdir -p "$OUT/$name"
  timeout "$(( $(left) - 15 ))" "$B/sparseworld" bench --config "$ROOT/configs/sparseworld_r50_704x256.yaml" \
    --device cuda --profile "/tmp/sw_$name" "$@" > "$OUT/$name/bench.json" 2> "$OUT/$name/bench.txt"
  echo "$name: rc=$?" | tee -a "$OUT/summary.txt"
  cp /tmp/sw_"$name"/*.md "$OUT/$name/" 2>/dev/null
  grep -h "profiled" "$OUT/$name/bench.txt" | tee -a "$OUT/summary.txt"
  for f in "$OUT/$name"/*.md; do [ -f "$f" ] && { echo "== $(basename "$f")"; sed -n 1,20p "$f"; } >> "$OUT/summary.txt"; done
}
if has profile && [ -x "$B/sparseworld" ]; then
  # one finetuning step of the paper config at batch 2 (SW_PROFILE_VARIANT, default fast/bf16)
  profile_stage profile_train 90 --mode train --variants "${SW_PROFILE_VARIANT:-fast/bf16}" --phase finetune --batch 2 \
    --steps 3 --model-warmup 2 --profile-iters 2
fi
if has profile_infer && [ -x "$B/sparseworld" ]; then
  # streaming inference, eager and replayed as a graph (SW_PROFILE_INFER_VARIANT)
  profile_stage profile_infer 60 --mode infer --variants "${SW_PROFILE_INFER_VARIANT:-fast/streaming,fast/streaming+graph}" \
    --steps 10 --model-warmup 3 --profile-iters 5
fi
synth_world() {  # the demo's world (scripts/demo.sh) in data/synth
  AD="$ROOT/data/synth"
  if [ ! -f "$AD/v1.0-synth/sample.json" ]; then
    t0=$(date +%s)
    "$B/sparseworld" synth --overwrite --out "$AD" --scenes 8 --samples-per-scene 40 --image-size 352x198 --seed 1 > "$OUT/synth.log" 2>&1
    echo "synth: rc=$?, $(( $(date +%s) - t0 )) s" | tee -a "$OUT/summary.txt"
  fi
  BACKBONE="$ROOT/data/synth_backbone_seg.pt"  # the demo's backbone pretraining (scripts/demo.sh stage 4)
  if [ ! -f "$BACKBONE" ]; then
    t0=$(date +%s)
    "$B/sparseworld" pretrain-backbone --config "$ROOT/configs/tiny.yaml" --set "data.dataroot=$AD" --out "$BACKBONE" \
      > "$OUT/pretrain_backbone.log" 2>&1
    echo "pretrain-backbone: rc=$?, $(( $(date +%s) - t0 )) s" | tee -a "$OUT/summary.txt"
  fi
}
if has sweep && [ -x "$B/sparseworld" ]; then
  synth_world
  SWD="$ROOT/runs/gpu_sweep"; J="${SW_SWEEP_JOBS:-6}"
  t0=$(date +%s)
  OMP_NUM_THREADS=$(( $(nproc) / J > 0 ? $(nproc) / J : 1 )) SW_BIN="$B/sparseworld" timeout "$(( $(left) - 15 ))" \
    bash "$ROOT/scripts/sweep.sh" "$AD" "${SW_SWEEP:-$ROOT/scripts/sweeps/forecast.txt}" --device cuda --jobs "$J" \
    --seeds "${SW_SWEEP_SEEDS:-17,2}" --out "$SWD" --set data.num_workers=2 \
    --set "model.backbone.pretrained=$BACKBONE" > "$OUT/sweep.txt" 2>&1
  rc=$?
  pkill -TERM -f "$B/sparseworld (train|eval)" 2>/dev/null && sleep 3  # runs a deadline cut; resumable next call
  echo "sweep: rc=$rc, $(( $(date +%s) - t0 )) s" | tee -a "$OUT/summary.txt"
  python3 "$ROOT/scripts/sweep_table.py" "$SWD" --out "$SWD/sweep_table.md" > /dev/null 2>&1
  mkdir -p "$OUT/sweep"
  cp "$SWD"/*.log "$SWD"/sweep_table.md "$OUT/sweep/" 2>/dev/null
  for m in "$SWD"/*/seed*/full/eval/metrics.json; do
    [ -f "$m" ] && cp "$m" "$OUT/sweep/$(echo "${m#$SWD/}" | cut -d/ -f1-2 | tr / .).metrics.json"
  done
  cat "$SWD/sweep_table.md" 2>/dev/null | head -30 | tee -a "$OUT/summary.txt"
fi
if has ablate && [ -x "$B/sparseworld" ]; then
  synth_world
  AW="$ROOT/runs/gpu_ablate"; J="${SW_ABLATE_JOBS:-4}"
  t0=$(date +%s)
  OMP_NUM_THREADS=$(( $(nproc) / J )) SW_BIN="$B/sparseworld" timeout "$(( $(left) - 15 ))" bash "$ROOT/scripts/ablate.sh" "$AD" \
    --device cuda --jobs "$J" --out "$AW" --set data.num_workers=3 > "$OUT/ablate.txt" 2>&1
  rc=$?
  pkill -TERM -f "$B/sparseworld (train|eval)" 2>/dev/null && sleep 3  # runs a deadline cut; resumable next call
  echo "ablate: rc=$rc, $(( $(date +%s) - t0 )) s" | tee -a "$OUT/summary.txt"
  tail -4 "$OUT/ablate.txt" | tee -a "$OUT/summary.txt"
  mkdir -p "$OUT/ablate"
  cp "$AW"/*.log "$AW"/timings.csv "$AW"/ablation_tables.md "$OUT/ablate/" 2>/dev/null
  for m in "$AW"/*/eval/metrics.json; do [ -f "$m" ] && cp "$m" "$OUT/ablate/$(basename "$(dirname "$(dirname "$m")")").metrics.json"; done
fi
echo "total: $(( $(date +%s) - START )) s" | tee -a "$OUT/summary.txt"
