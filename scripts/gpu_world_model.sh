#!/usr/bin/env bash
# The world model on one GPU, as one command (docs/training.md, "One GPU"):
#   a larger synthetic world (24 scenes x 40 key frames, 6 held out) -> backbone pretraining on its semantic maps
#   -> configs/synth_gpu.yaml trained -> learning curves -> evaluation on every held-out sample -> metrics.json.
# Usage: scripts/gpu_world_model.sh [--deadline SECONDS] [--eval-partial] [--seed S] [--device cuda|cpu|auto]
#                                    [--gt complete|observed] [--set key=value ...]
#   --deadline: stop training SECONDS after the start, less two minutes for the evaluation (checkpoint written,
#               exit 130); the same command later resumes where it stopped (training is resumed exactly, finished
#               stages are skipped).
#   --eval-partial: when the deadline stops the training, evaluate its latest checkpoint anyway (metrics of a
#               schedule cut short; the step it stopped at is in the log and in train_walls.txt).
#   --gt:       the world's Occ3D GT (`sparseworld synth --gt`, docs/synth.md): complete (default) or observed; an
#               observed world and its run live in data/synth_gpu_observed and work_dirs/synth_gpu_observed.
# Environment: SW_BIN (default build-gpu/sparseworld, else build/sparseworld), SW_GPU_DATA (data/synth_gpu),
#   SW_GPU_WORK (work_dirs/synth_gpu), OUT (also copy the results there).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"
T0=$(date +%s)
DEADLINE=0; DEVICE=auto; SETS=(); PARTIAL=0; GT=complete
while [ $# -gt 0 ]; do
  case "$1" in
    --deadline) DEADLINE="$2"; shift ;;
    --eval-partial) PARTIAL=1 ;;
    --seed) SETS+=(--set "seed=$2"); shift ;;
    --device) DEVICE="$2"; shift ;;
    --gt) GT="$2"; shift ;;
    --set) SETS+=(--set "$2"); shift ;;
    *) echo "gpu_world_model.sh: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
BIN="${SW_BIN:-}"
if [ -z "$BIN" ]; then BIN="$ROOT/build-gpu/sparseworld"; [ -x "$BIN" ] || BIN="$ROOT/build/sparseworld"; fi
[ -x "$BIN" ] || { echo "gpu_world_model.sh: $BIN not built (scripts/build_gpu.sh or scripts/build.sh)" >&2; exit 2; }
case "$GT" in
  complete) SUFFIX="" ;;
  observed) SUFFIX="_observed" ;;
  *) echo "gpu_world_model.sh: --gt must be complete or observed, got $GT" >&2; exit 2 ;;
esac
DATA="${SW_GPU_DATA:-data/synth_gpu$SUFFIX}"
WORK="${SW_GPU_WORK:-work_dirs/synth_gpu$SUFFIX}"
CONFIG=configs/synth_gpu.yaml
left() { echo $(( DEADLINE - ($(date +%s) - T0) )); }
say() { echo "gpu_world_model: $* ($(( $(date +%s) - T0 )) s)"; }

stamp="$DATA/.demo_gpu_24x40_seed5_gt-$GT"  # (a .demo_* name: synth --overwrite may replace it)
if [ "$GT" = complete ] && [ -f "$DATA/.world_24x40_seed5" ]; then  # the same world under its earlier stamp
  mv "$DATA/.world_24x40_seed5" "$stamp"
fi
if [ ! -f "$stamp" ]; then
  say "generating the synthetic world (24 scenes x 40 key frames, 6 held out, $GT GT) in $DATA"
  "$BIN" synth --overwrite --out "$DATA" --scenes 24 --samples-per-scene 40 --image-size 352x198 --seed 5 --gt "$GT"
  touch "$stamp"
  if [ -d "$WORK" ]; then  # its checkpoints and backbone belong to the world just replaced
    old="$WORK.$(date +%Y%m%d-%H%M%S)"
    say "$WORK holds a run on the earlier world; moved to $old"
    mv "$WORK" "$old"
  fi
fi
"$BIN" data check --dataroot "$DATA" --version v1.0-synth > /dev/null
mkdir -p "$WORK"
BACKBONE="$WORK/backbone_seg.pt"
if [ ! -f "$BACKBONE" ]; then
  say "pretraining the ResNet-18 on the world's semantic maps"
  "$BIN" pretrain-backbone --config "$CONFIG" --set "data.dataroot=$DATA" --device "$DEVICE" --steps 800 --batch 16 \
    --out "$BACKBONE" --json "$WORK/backbone_seg.json"
fi
say "training $CONFIG into $WORK"
t_train=$(date +%s)
cmd=("$BIN" train --config "$CONFIG" --set "data.dataroot=$DATA" --set "work_dir=$WORK" \
  --set "model.backbone.pretrained=$BACKBONE" "${SETS[@]}" --device "$DEVICE" --resume auto)
rc=0
if [ "$DEADLINE" -gt 0 ]; then
  # leave time for the evaluation and the copies: SIGTERM makes train finish its step and write a checkpoint
  budget=$(( $(left) - 120 ))
  [ "$budget" -gt 30 ] || { say "no time left to train before the deadline"; exit 130; }
  timeout --signal=TERM --kill-after=60 "$budget" "${cmd[@]}" || rc=$?
else
  "${cmd[@]}" || rc=$?
fi
echo "train wall $(( $(date +%s) - t_train )) s, rc $rc" >> "$WORK/train_walls.txt"
say "training: rc $rc, $(( $(date +%s) - t_train )) s this call; wall per call in $WORK/train_walls.txt"
"$BIN" plot --log "$WORK/metrics.jsonl" --out "$WORK/curves.png" || true
if [ "$rc" -ne 0 ]; then
  [ "$rc" -eq 124 ] || [ "$rc" -eq 130 ] || { say "training failed (rc $rc)"; exit "$rc"; }
  say "training stopped by the deadline; run the same command again to continue"
  if [ "$PARTIAL" -eq 0 ]; then
    [ -n "${OUT:-}" ] && cp "$WORK/metrics.jsonl" "$WORK/train_walls.txt" "$WORK/curves.png" "$OUT/" 2>/dev/null
    exit 130
  fi
  say "--eval-partial: evaluating the checkpoint of the cut schedule"
fi
say "evaluating on every held-out sample"
"$BIN" eval --config "$CONFIG" --set "data.dataroot=$DATA" --set "work_dir=$WORK" \
  --set "model.backbone.pretrained=$BACKBONE" "${SETS[@]}" --device "$DEVICE" \
  --checkpoint "$WORK/checkpoints/latest.pt" --out "$WORK/eval"
cat "$WORK/eval/forecast_table.md"
if [ -n "${OUT:-}" ]; then
  mkdir -p "$OUT/synth_gpu"
  cp "$WORK/eval/metrics.json" "$WORK/eval/forecast_table.md" "$WORK/metrics.jsonl" "$WORK/train_walls.txt" \
    "$WORK/curves.png" "$WORK/backbone_seg.json" "$WORK/log.txt" "$OUT/synth_gpu/" 2>/dev/null || true
fi
say "done"
[ "$rc" -eq 0 ] || exit 130
