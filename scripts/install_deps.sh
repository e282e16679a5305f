#!/usr/bin/env bash
# Installs exactly the Debian/Ubuntu packages SparseWorld needs (idempotent; a no-op when all are present).
# Usage: scripts/install_deps.sh            (needs root or sudo for apt-get when something is missing)
set -euo pipefail

PKGS=(
  build-essential cmake ninja-build pkg-config   # (ccache is used when installed: docs/development.md)
  libtorch-dev            # LibTorch 1.13 (CPU)
  libopenblas0-openmp     # its matrix products: without it libblas.so.3 is the netlib reference implementation and
                          # a training step is ~1.4x slower (docs/performance.md, "CPU BLAS"); the OpenMP build shares
                          # LibTorch's OpenMP threads instead of starting a pool of its own
  libblas3                # that reference implementation beside it (alternatives priority 10, OpenBLAS 95): for the
                          # test that the program names a reference BLAS when it gets one (tests/core/test_blas.cpp)
  libeigen3-dev libopencv-dev libyaml-cpp-dev libspdlog-dev libfmt-dev libcli11-dev
  libgtest-dev googletest zlib1g-dev libpng-dev libjpeg62-turbo-dev
  libgloo-dev             # headers of the Gloo backend inside LibTorch (c10d ProcessGroupGloo)
  python3-torch python3-numpy   # interoperability tests (TorchScript from Python, checkpoint converter)
  python3-pil             # the Pillow-equality tests of the BICUBIC resize (tests/data/test_image.cpp)
)

missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#PKGS[@]} packages present"
  exit 0
fi
echo "install_deps: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
$SUDO apt-get update -qq
# Ubuntu names libjpeg-turbo's dev package libjpeg-turbo8-dev
if ! apt-cache show libjpeg62-turbo-dev >/dev/null 2>&1; then
  missing=("${missing[@]/libjpeg62-turbo-dev/libjpeg-turbo8-dev}")
fi
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
