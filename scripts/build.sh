#!/usr/bin/env bash
# Configures and builds (Release) into ${SW_BUILD_DIR:-build}. Extra arguments go to cmake.
#   SW_TARGETS="sparseworld test_core": build only these targets (default: everything)
#   SW_BUILD_QUIET=1: one progress line instead of the compiler output; the whole log goes to <build>/build.log and
#                     its last lines are printed when the build fails
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${SW_BUILD_DIR:-$ROOT/build}"
GEN=()
command -v ninja >/dev/null && GEN=(-G Ninja)
TARGETS=()
for t in ${SW_TARGETS:-}; do TARGETS+=(--target "$t"); done
QUIET="${SW_BUILD_QUIET:-0}"
mkdir -p "$BUILD"
LOG="$BUILD/build.log"
configure() {
  if [ ! -f "$BUILD/CMakeCache.txt" ]; then
    cmake -S "$ROOT" -B "$BUILD" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release "$@"
  elif [ $# -gt 0 ]; then
    cmake "$BUILD" "$@"
  fi
}
if [ "$QUIET" != 1 ]; then
  configure "$@"
  cmake --build "$BUILD" -j "${SW_JOBS:-$(nproc)}" "${TARGETS[@]}"
  exit 0
fi
: > "$LOG"
if ! configure "$@" >> "$LOG" 2>&1; then
  tail -30 "$LOG" >&2
  echo "build: configuring failed; the whole log is $LOG" >&2
  exit 1
fi
start=$(date +%s)
set +e
# the progress line is drawn by bash, not awk: mawk (Debian's default awk) reads a pipe in large blocks, so its line
# appeared only once the build had finished
progress() {
  local line n m el eta f now
  while IFS= read -r line; do
    [[ "$line" =~ ^\[([0-9]+)/([0-9]+)\] ]] || continue
    n=${BASH_REMATCH[1]}; m=${BASH_REMATCH[2]}
    printf -v now '%(%s)T' -1
    el=$(( now - start ))
    eta=""
    [ "$n" -gt 3 ] && eta=", about $(( (el * (m - n) / n + 59) / 60 )) min left"
    f=${line##* }; f=${f/#*\/src\//src/}; f=${f/#*\/tests\//tests/}
    printf "\r\033[K  build: %d/%d steps, %d:%02d elapsed%s  %s" "$n" "$m" $(( el / 60 )) $(( el % 60 )) "$eta" "${f:0:50}"
  done
  printf "\r\033[K"
}
cmake --build "$BUILD" -j "${SW_JOBS:-$(nproc)}" "${TARGETS[@]}" 2>&1 | tee -a "$LOG" | progress
rc=${PIPESTATUS[0]}
set -e
if [ "$rc" -ne 0 ]; then
  grep -E "error|FAILED" "$LOG" | head -20 >&2
  echo "build: failed (exit $rc); the whole log is $LOG" >&2
  exit "$rc"
fi
el=$(( $(date +%s) - start ))
echo "  build: done in $((el / 60)) min $((el % 60)) s (log: $LOG)"
