#!/usr/bin/env bash
# The main job on a fresh machine, on the embedded synthetic default:
#   install what is missing -> build -> generate the synthetic world (nuScenes + Occ3D layout) ->
#   pretrain the image backbone on the world's per-pixel semantic maps (the stand-in for a nuImages backbone) ->
#   train configs/tiny.yaml (progress display) -> learning-curve PNG -> evaluate on the held-out synthetic scenes -> metrics.json.
#   -> pictures (BEV + cameras per sample, GIF of the drive).
# Environment knobs: SW_DEMO_SCENES (8), SW_DEMO_SAMPLES (40), SW_DEMO_EPOCHS (config), SW_DEMO_DATA (data/synth),
#   SW_DEMO_VIS_SAMPLES (28: pictures of the first held-out scene).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"
T0=$(date +%s)
stage() {  # stage N/7 with what it does and how long it takes on 2 cores
  echo "demo: [$1/7] $2 ($3; $(( ($(date +%s) - T0) / 60 )) min so far)"
}
stage 1 "installing missing Debian packages" "a few minutes on a fresh machine, else instant"
"$ROOT/scripts/install_deps.sh"
stage 2 "building the sparseworld program" "about 6 min on 2 cores the first time, seconds after that"
SW_TARGETS=sparseworld SW_BUILD_QUIET=1 "$ROOT/scripts/build.sh"
BIN="${SW_BUILD_DIR:-$ROOT/build}/sparseworld"
DATA="${SW_DEMO_DATA:-data/synth}"
SCENES="${SW_DEMO_SCENES:-8}"
SAMPLES="${SW_DEMO_SAMPLES:-40}"
WORK=work_dirs/tiny
EXTRA=()
[ -n "${SW_DEMO_EPOCHS:-}" ] && EXTRA+=(--set "train.epochs=${SW_DEMO_EPOCHS}")

stamp="$DATA/.demo_${SCENES}x${SAMPLES}"
if [ ! -f "$stamp" ] || [ ! -d "$DATA/semantic" ]; then  # (worlds written before the semantic maps lack them)
  stage 3 "generating the synthetic world ($SCENES scenes x $SAMPLES key frames) in $DATA" "about 1 min"
  rm -f "$WORK/backbone_seg.pt"  # a new world: its backbone is pretrained again
  # --overwrite replaces an earlier world whole (and refuses a folder holding anything synth did not write)
  "$BIN" synth --overwrite --out "$DATA" --scenes "$SCENES" --samples-per-scene "$SAMPLES" --image-size 352x198 --seed 1
  touch "$stamp"
else
  stage 3 "the synthetic world in $DATA is already there ($SCENES scenes x $SAMPLES key frames)" "nothing to do"
fi
"$BIN" data check --dataroot "$DATA" --version v1.0-synth

# a run folder of another config or demo version cannot be resumed (train refuses a changed config): keep it
# under a dated name and start afresh
recipe="$( (cat configs/tiny.yaml configs/sparseworld_r50_704x256.yaml "$ROOT/scripts/demo.sh"; echo "$DATA ${EXTRA[*]:-}") | sha1sum | cut -c1-16)"
if [ -d "$WORK" ] && [ "$(cat "$WORK/.demo_recipe" 2>/dev/null)" != "$recipe" ]; then
  old="$WORK.$(date +%Y%m%d-%H%M%S)"
  echo "demo: $WORK holds a run of another config or demo version; moved to $old"
  mv "$WORK" "$old"
fi
mkdir -p "$WORK"
echo "$recipe" > "$WORK/.demo_recipe"
BACKBONE="$WORK/backbone_seg.pt"
if [ ! -f "$BACKBONE" ]; then
  stage 4 "pretraining the ResNet-18 on the synthetic world's semantic maps into $BACKBONE" "about 1.5 min"
  "$BIN" pretrain-backbone --config configs/tiny.yaml --set "data.dataroot=$DATA" --out "$BACKBONE" \
    --json "$WORK/backbone_seg.json"
fi
stage 5 "training configs/tiny.yaml into $WORK" "about 17 min; the progress line shows the time left"
"$BIN" train --config configs/tiny.yaml --set "data.dataroot=$DATA" --set "work_dir=$WORK" \
  --set "model.backbone.pretrained=$BACKBONE" "${EXTRA[@]}" --resume auto
CKPT="$WORK/checkpoints/latest.pt"
"$BIN" plot --log "$WORK/metrics.jsonl" --out "$WORK/curves.png"
echo "demo: learning curves in $WORK/curves.png"

stage 6 "evaluating $CKPT on the held-out synthetic scenes" "about 1 min"
"$BIN" eval --config configs/tiny.yaml --set "data.dataroot=$DATA" --set "work_dir=$WORK" "${EXTRA[@]}" \
  --set "model.backbone.pretrained=$BACKBONE" --checkpoint "$CKPT" --out "$WORK/eval" --save-predictions
cat "$WORK/eval/forecast_table.md"
echo "demo: metrics in $WORK/eval/metrics.json"

# pictures of the first held-out scene: BEV / camera PNGs per sample and a GIF of the drive
VIS_SAMPLES="${SW_DEMO_VIS_SAMPLES:-28}"
stage 7 "drawing $VIS_SAMPLES samples into $WORK/pictures" "under a minute"
"$BIN" visualize --pred "$WORK/eval" --dataroot "$DATA" --out "$WORK/pictures" --max-samples "$VIS_SAMPLES" \
  | tee "$WORK/pictures.txt"
echo "demo: $(grep -c '_bev.png$' "$WORK/pictures.txt") BEV pictures, $(grep -c '_cameras.png$' "$WORK/pictures.txt") camera pictures, animation(s):"
grep '\.gif$' "$WORK/pictures.txt"
echo "demo: done in $(( ($(date +%s) - T0) / 60 )) min"
