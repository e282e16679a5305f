#!/usr/bin/env bash
# Every `sparseworld` subcommand of a user's day, run from an instrumented build (SW_SANITIZE=address,undefined):
# synth -> data check -> train (2 short epochs) -> resume -> tass show -> plot -> eval (predictions saved) ->
# visualize -> export --verify -> infer (streaming) -> bench infer. Any sanitizer report aborts the command, so the
# first failing step is named. docs/development.md, "Sanitizer build".
# Usage: scripts/sanitize_cli.sh [BUILD_DIR (default build-asan)] [WORK_DIR (default /tmp/sw_sanitize_cli)]
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
B="$(cd "${1:-$ROOT/build-asan}" && pwd)"
W="${2:-/tmp/sw_sanitize_cli}"
SW="$B/sparseworld"
[ -x "$SW" ] || { echo "sanitize_cli: $SW not built" >&2; exit 2; }
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=0:abort_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}"
rm -rf "$W"
mkdir -p "$W"
D="$W/data"
CFG=(--config "$ROOT/configs/tiny.yaml" --set "data.dataroot=$D" --set "work_dir=$W/run"
     --set train.epochs=2 --set train.max_iters_per_epoch=2 --set train.finetune_epoch=1)
step() {
  local name=$1; shift
  local t0=$(date +%s)
  if "$@" > "$W/$name.log" 2>&1; then
    echo "sanitize_cli: $name ok ($(( $(date +%s) - t0 )) s)"
  else
    echo "sanitize_cli: $name FAILED (rc $?), log $W/$name.log:" >&2
    tail -40 "$W/$name.log" >&2
    exit 1
  fi
}
step synth "$SW" synth --out "$D" --scenes 3 --samples-per-scene 16 --val-scenes 1 --image-size 352x198 --seed 1
step data_check "$SW" data check --dataroot "$D" --version v1.0-synth
step train "$SW" train "${CFG[@]}"
step resume "$SW" train "${CFG[@]}" --set train.epochs=3 --resume auto --allow-config-change
CKPT="$W/run/checkpoints/latest.pt"
step tass_show "$SW" tass show --checkpoint "$CKPT" --rows 3
if "$SW" plot --help > /dev/null 2>&1; then step plot "$SW" plot --log "$W/run/metrics.jsonl" --out "$W/curves.png"; fi
step eval "$SW" eval "${CFG[@]}" --checkpoint "$CKPT" --out "$W/eval" --save-predictions --max-samples 3
step visualize "$SW" visualize --pred "$W/eval" --dataroot "$D" --out "$W/pictures" --max-samples 2
step export "$SW" export --config "$ROOT/configs/tiny.yaml" --checkpoint "$CKPT" --out "$W/model.pt" --verify
SCENE="$(grep -o '"name": *"[^"]*"' "$D/v1.0-synth/scene.json" | tail -1 | sed 's/.*"\([^"]*\)"$/\1/')"
step infer "$SW" infer --config "$ROOT/configs/tiny.yaml" --checkpoint "$CKPT" --dataroot "$D" --scene "$SCENE" \
  --out "$W/infer" --device cpu
step bench_infer "$SW" bench --mode infer --config "$ROOT/configs/tiny.yaml" --device cpu --steps 1 --model-warmup 0 \
  --variants caching-allocator/streaming
echo "sanitize_cli: every step passed without a sanitizer report ($SW)"
