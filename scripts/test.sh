#!/usr/bin/env bash
# The test command (what CI runs): installs missing packages, builds (Release), runs the whole suite.
# Usage: scripts/test.sh [ctest args...]     e.g. scripts/test.sh -R test_core
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
"$ROOT/scripts/install_deps.sh"
"$ROOT/scripts/build.sh"
# the C++ that only a CUDA build compiles, syntax-checked against the CUDA headers (where nvcc and LibTorch's
# c10/cuda headers exist, as on CI; docs/gpu.md)
if [ $# -eq 0 ] && command -v nvcc > /dev/null && [ -d /usr/include/c10/cuda ]; then
  rc=0
  "$ROOT/scripts/check_cuda_glue.sh" "${SW_BUILD_DIR:-$ROOT/build}" || rc=$?
  if [ $rc -eq 3 ]; then echo "check_cuda_glue: skipped (see the line above)"; elif [ $rc -ne 0 ]; then exit $rc; fi
fi
cd "${SW_BUILD_DIR:-$ROOT/build}"
ctest --output-on-failure -j "${SW_TEST_JOBS:-2}" "$@"
