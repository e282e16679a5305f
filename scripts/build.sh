#!/usr/bin/env bash
# Configures and builds (Release) into ${SW_BUILD_DIR:-build}. Extra arguments go to cmake.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${SW_BUILD_DIR:-$ROOT/build}"
GEN=()
command -v ninja >/dev/null && GEN=(-G Ninja)
if [ ! -f "$BUILD/CMakeCache.txt" ]; then
  cmake -S "$ROOT" -B "$BUILD" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release "$@"
elif [ $# -gt 0 ]; then
  cmake "$BUILD" "$@"
fi
cmake --build "$BUILD" -j "${SW_JOBS:-$(nproc)}"
