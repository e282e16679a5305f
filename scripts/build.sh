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
cmake --build "$BUILD" -j "${SW_JOBS:-$(nproc)}" "${TARGETS[@]}" 2>&1 | tee -a "$LOG" |
  awk -v start="$start" '
    /^\[[0-9]+\/[0-9]+\]/ {
      split(substr($1, 2, length($1) - 2), nm, "/"); n = nm[1]; m = nm[2]
      el = systime() - start
      eta = (n > 3) ? sprintf(", about %d min left", (el * (m - n) / n + 59) / 60) : ""
      f = $NF; sub(".*/src/", "src/", f); sub(".*/tests/", "tests/", f)
      printf "\r\033[K  build: %d/%d steps, %d:%02d elapsed%s  %s", n, m, el / 60, el % 60, eta, substr(f, 1, 50)
      fflush()
    }
    END { printf "\r\033[K" }'
rc=${PIPESTATUS[0]}
set -e
if [ "$rc" -ne 0 ]; then
  grep -E "error|FAILED" "$LOG" | head -20 >&2
  echo "build: failed (exit $rc); the whole log is $LOG" >&2
  exit "$rc"
fi
el=$(( $(date +%s) - start ))
echo "  build: done in $((el / 60)) min $((el % 60)) s (log: $LOG)"
