#!/usr/bin/env bash
# Builds and tests SparseWorld on an air-gapped CUDA host against the PyTorch wheel's LibTorch and the
# prefix made by scripts/pack_offline_deps.sh (OpenCV off: images decode through libjpeg-turbo).
# Usage: scripts/build_gpu.sh [--no-test] [--keep-going] [--deps DIR] [--build DIR]
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
DEPS="$ROOT/.deps/offline"
BUILD="$ROOT/build-gpu"
RUN_TESTS=1
KEEP_GOING=()
while [ $# -gt 0 ]; do
  case "$1" in
    --no-test) RUN_TESTS=0 ;;
    --keep-going) KEEP_GOING=(-- -k 0) ;;  # build every target that can be built, then test those
    --deps) DEPS="$2"; shift ;;
    --build) BUILD="$2"; shift ;;
    *) echo "build_gpu.sh: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
PY="${SW_PYTHON:-$(command -v python3)}"
[ -d "$DEPS/lib" ] || { echo "build_gpu.sh: $DEPS missing; run scripts/pack_offline_deps.sh on a Debian machine and carry it" >&2; exit 2; }
TORCH_PREFIX="$("$PY" -c 'import torch; print(torch.utils.cmake_prefix_path)')"
echo "build_gpu: torch $("$PY" -c 'import torch; print(torch.__version__, torch.version.cuda)') at $TORCH_PREFIX"
ARCH="${SW_CUDA_ARCH:-90}"
# nccl.h of the nvidia-nccl wheel (for c10d ProcessGroupNCCL); empty when absent
NCCL_INC="$("$PY" - <<'PYEOF' 2>/dev/null || true
import os, glob
try:
    import nvidia.nccl as n
    roots = list(n.__path__)
except Exception:
    roots = []
for r in roots:
    for h in glob.glob(os.path.join(r, "include", "nccl.h")):
        print(os.path.dirname(h)); raise SystemExit
PYEOF
)"
echo "build_gpu: nccl.h in '${NCCL_INC:-<not found>}'"
t0=$(date +%s)
# SW_GPU_UNITY=ON: the unity build (docs/development.md); off here until a CUDA build of it has been compiled on a
# GPU host (its batches hold the SW_WITH_CUDA code, which the CPU build only syntax-checks file by file)
cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$TORCH_PREFIX" -DSW_OFFLINE_DEPS="$DEPS" -DSW_USE_OPENCV=OFF \
  -DSW_PYTHON="$PY" -DSW_CUDA_ARCHITECTURES="$ARCH" -DSW_EXTRA_INCLUDE_DIRS="$NCCL_INC" \
  -DSW_UNITY_BUILD="${SW_GPU_UNITY:-OFF}"
# SW_TARGETS="sparseworld test_train": build only these (e.g. a short device call), default everything
TARGETS=()
for t in ${SW_TARGETS:-}; do TARGETS+=(--target "$t"); done
cmake --build "$BUILD" -j "${SW_JOBS:-$(nproc)}" "${TARGETS[@]}" "${KEEP_GOING[@]}" || [ ${#KEEP_GOING[@]} -gt 0 ]
t1=$(date +%s)
echo "build_gpu: build took $((t1 - t0)) s"
if [ "$RUN_TESTS" = 1 ]; then
  cd "$BUILD"
  ctest --output-on-failure -j "${SW_TEST_JOBS:-4}"
  echo "build_gpu: tests took $(( $(date +%s) - t1 )) s"
fi
