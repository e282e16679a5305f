#!/usr/bin/env bash
# Trains and evaluates every ablation overlay of configs/ablations/ (plus the full model) on one dataset and budget,
# then writes the paper's ablation tables (components, ego state / cross-attention, scheduling strategy).
#
# Usage: scripts/ablate.sh DATAROOT [--config C] [--epochs E] [--finetune-epoch F] [--iters-per-epoch I]
#                          [--eval-samples M] [--only a,b,...] [--out DIR] [--device cpu|cuda|auto] [--jobs N]
#                          [--set key=value ...]
#   defaults: --config configs/tiny.yaml, the config's epochs / iterations, all val samples, --out work_dirs/ablate
#   --only: overlay names (file names without .yaml) or "full"; overlays that do not apply to the base config
#   (e.g. refine_72pts needs 6 decoder layers) are skipped with the reason unless named in --only
#   --jobs: runs at once (each LibTorch process uses one compute thread on a 2-core machine; default 1)
#   --set: a dotted config override applied to every run (training and evaluation), e.g. --set data.num_workers=4
# Each run lives in DIR/<name>/ (resumable: a re-run continues unfinished trainings and skips finished evals).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
if [ $# -lt 1 ]; then sed -n 2,12p "$0" | sed 's/^# \{0,1\}//'; exit 2; fi
DATA="$1"; shift
CONFIG="$ROOT/configs/tiny.yaml"
OUT="work_dirs/ablate"
DEVICE=auto
ONLY=""
JOBS=1
SETS=()
EVAL_EXTRA=()
while [ $# -gt 0 ]; do
  case "$1" in
    --config) CONFIG="$2"; shift ;;
    --epochs) SETS+=(--set "train.epochs=$2"); shift ;;
    --finetune-epoch) SETS+=(--set "train.finetune_epoch=$2"); shift ;;
    --iters-per-epoch) SETS+=(--set "train.max_iters_per_epoch=$2"); shift ;;
    --eval-samples) EVAL_EXTRA+=(--max-samples "$2"); shift ;;
    --only) ONLY="$2"; shift ;;
    --out) OUT="$2"; shift ;;
    --device) DEVICE="$2"; shift ;;
    --jobs) JOBS="$2"; shift ;;
    --set) SETS+=(--set "$2"); shift ;;
    *) echo "ablate.sh: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
BIN="${SW_BIN:-${SW_BUILD_DIR:-$ROOT/build}/sparseworld}"
[ -x "$BIN" ] || { echo "ablate.sh: $BIN not built; run scripts/build.sh first" >&2; exit 2; }
[ -d "$DATA" ] || { echo "ablate.sh: dataroot $DATA not found" >&2; exit 2; }
PY="$(command -v python3)"

names=(full)
for f in "$ROOT"/configs/ablations/*.yaml; do names+=("$(basename "$f" .yaml)"); done
if [ -n "$ONLY" ]; then
  IFS=, read -r -a wanted <<< "$ONLY"
  for w in "${wanted[@]}"; do
    [[ " ${names[*]} " == *" $w "* ]] || { echo "ablate.sh: unknown ablation '$w' (known: ${names[*]})" >&2; exit 2; }
  done
  names=("${wanted[@]}")
fi
mkdir -p "$OUT"
t_all=$(date +%s)
run_one() {
  local name="$1" work="$OUT/$1" t0 t1 ckpt
  local cfgs=(--config "$CONFIG")
  [ "$name" != full ] && cfgs+=(--config "$ROOT/configs/ablations/$name.yaml")
  if [ -f "$work/eval/metrics.json" ]; then echo "ablate: $name done already ($work/eval/metrics.json)"; return 0; fi
  t0=$(date +%s)
  echo "ablate: training $name -> $work"
  "$BIN" train "${cfgs[@]}" --set "data.dataroot=$DATA" --set "work_dir=$work" "${SETS[@]}" --device "$DEVICE" \
    --resume auto --no-progress > "$work.train.log" 2>&1 || { echo "ablate: $name training failed:"; tail -20 "$work.train.log"; return 1; }
  ckpt="$work/checkpoints/latest.pt"
  t1=$(date +%s)
  echo "ablate: evaluating $name ($ckpt)"
  "$BIN" eval "${cfgs[@]}" --set "data.dataroot=$DATA" --set "work_dir=$work" "${SETS[@]}" --device "$DEVICE" \
    --checkpoint "$ckpt" --out "$work/eval" --no-progress "${EVAL_EXTRA[@]}" > "$work.eval.log" 2>&1 \
    || { echo "ablate: $name evaluation failed:"; tail -20 "$work.eval.log"; return 1; }
  echo "ablate: $name: train $((t1 - t0)) s, eval $(( $(date +%s) - t1 )) s"
  echo "$name,$((t1 - t0)),$(( $(date +%s) - t1 ))" >> "$OUT/timings.csv"
}
fail=0
for name in "${names[@]}"; do
  cfgs=(--config "$CONFIG")
  [ "$name" != full ] && cfgs+=(--config "$ROOT/configs/ablations/$name.yaml")
  if ! why=$("$BIN" config show "${cfgs[@]}" "${SETS[@]}" 2>&1 >/dev/null); then
    if [ -z "$ONLY" ]; then echo "ablate: skipping $name: ${why#*error: }"; continue; fi
    echo "ablate: $name does not apply to $CONFIG: $why" >&2; exit 2
  fi
  while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n || fail=1; done
  run_one "$name" &
done
while [ "$(jobs -rp | wc -l)" -gt 0 ]; do wait -n || fail=1; done
[ $fail = 0 ] || { echo "ablate: some runs failed (above); the tables cover the finished ones" >&2; }
"$PY" "$ROOT/scripts/ablation_tables.py" "$OUT" --out "$OUT/ablation_tables.md"
echo "ablate: all runs in $(( $(date +%s) - t_all )) s; tables in $OUT/ablation_tables.md"
exit $fail
