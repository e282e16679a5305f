#!/usr/bin/env bash
# Trains and evaluates several config-override sets side by side (a hyper-parameter sweep), each for one or more
# seeds, with one budget, then tabulates the forecast against the copy-the-current-frame baseline.
#
# Usage: scripts/sweep.sh DATAROOT SWEEPFILE [--out DIR] [--seeds 17,2] [--jobs N] [--device cpu|cuda|auto]
#                         [--config C] [--set key=value ...]
#   SWEEPFILE: one run per line, "NAME [key=value ...]" (overrides as for --set; '#' starts a comment)
#   --seeds: each run is trained once per seed (--set seed=S); default: the config's seed
#   --jobs: trainings at once (default 1); --set: an override applied to every run
# Each (run, seed) is scripts/ablate.sh --only full in DIR/NAME/seedS/ (resumable); the table goes to
# DIR/sweep_table.md (scripts/sweep_table.py).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
if [ $# -lt 2 ]; then sed -n 2,11p "$0" | sed 's/^# \{0,1\}//'; exit 2; fi
DATA="$1"; SWEEP="$2"; shift 2
OUT="work_dirs/sweep"; SEEDS=""; JOBS=1; DEVICE=auto; CONFIG="$ROOT/configs/tiny.yaml"; SETS=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) OUT="$2"; shift ;;
    --seeds) SEEDS="$2"; shift ;;
    --jobs) JOBS="$2"; shift ;;
    --device) DEVICE="$2"; shift ;;
    --config) CONFIG="$2"; shift ;;
    --set) SETS+=(--set "$2"); shift ;;
    *) echo "sweep.sh: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
[ -f "$SWEEP" ] || { echo "sweep.sh: sweep file $SWEEP not found" >&2; exit 2; }
BIN="${SW_BIN:-${SW_BUILD_DIR:-$ROOT/build}/sparseworld}"
[ -x "$BIN" ] || { echo "sweep.sh: $BIN not built; run scripts/build.sh first" >&2; exit 2; }
if [ -z "$SEEDS" ]; then SEEDS="$("$BIN" config show --config "$CONFIG" | sed -n 's/^seed: *//p')"; fi
IFS=, read -r -a seeds <<< "$SEEDS"
mkdir -p "$OUT"
cp "$SWEEP" "$OUT/sweep.txt"
# validate every line before starting anything: a typo in the last run should not cost the first ones
names=(); declare -A sets_of
while read -r name rest; do
  [ -z "$name" ] && continue
  [[ "$name" == \#* ]] && continue
  [[ -n "${sets_of[$name]+x}" ]] && { echo "sweep.sh: run name '$name' appears twice in $SWEEP" >&2; exit 2; }
  args=()
  for kv in $rest; do args+=(--set "$kv"); done
  "$BIN" config show --config "$CONFIG" "${SETS[@]}" "${args[@]}" > /dev/null \
    || { echo "sweep.sh: run '$name' of $SWEEP: bad overrides" >&2; exit 2; }
  names+=("$name"); sets_of[$name]="$rest"
done < <(sed 's/#.*//' "$SWEEP")
[ ${#names[@]} -gt 0 ] || { echo "sweep.sh: $SWEEP lists no run" >&2; exit 2; }
t_all=$(date +%s); fail=0
for name in "${names[@]}"; do
  for s in "${seeds[@]}"; do
    args=()
    for kv in ${sets_of[$name]}; do args+=(--set "$kv"); done
    while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n || fail=1; done
    echo "sweep: $name seed $s: ${sets_of[$name]:-(no overrides)}"
    SW_BIN="$BIN" bash "$ROOT/scripts/ablate.sh" "$DATA" --config "$CONFIG" --only full --out "$OUT/$name/seed$s" \
      --device "$DEVICE" "${SETS[@]}" --set "seed=$s" "${args[@]}" > "$OUT/$name.seed$s.log" 2>&1 \
      || { echo "sweep: $name seed $s failed (see $OUT/$name.seed$s.log)"; false; } &
  done
done
while [ "$(jobs -rp | wc -l)" -gt 0 ]; do wait -n || fail=1; done
python3 "$ROOT/scripts/sweep_table.py" "$OUT" --out "$OUT/sweep_table.md"
echo "sweep: ${#names[@]} runs x ${#seeds[@]} seeds in $(( $(date +%s) - t_all )) s; table in $OUT/sweep_table.md"
exit $fail
