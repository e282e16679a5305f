#!/usr/bin/env bash
# Packs what a build on an air-gapped CUDA host needs besides LibTorch and CUDA into one folder
# (headers of the header-only libraries, static yaml-cpp / libjpeg-turbo / zlib / googletest), from this
# Debian machine's packages. The GPU build (scripts/build_gpu.sh) points SW_OFFLINE_DEPS at it.
# Usage: scripts/pack_offline_deps.sh [OUT_DIR]     (default: .deps/offline, ignored by git; < 20 MB)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
OUT="${1:-$ROOT/.deps/offline}"
"$ROOT/scripts/install_deps.sh" >/dev/null
MA="$(gcc -print-multiarch 2>/dev/null || echo x86_64-linux-gnu)"
LIB="/usr/lib/$MA"
rm -rf "$OUT"
mkdir -p "$OUT/include" "$OUT/lib"

# header-only libraries (Eigen without its unsupported/ modules and docs)
mkdir -p "$OUT/include/eigen3"
cp -r /usr/include/eigen3/Eigen "$OUT/include/eigen3/"
# spdlog + its fmt go to include_first/: the wheel's LibTorch ships a newer fmt under torch/include, which
# must not shadow the one spdlog was written for
mkdir -p "$OUT/include_first"
cp -r /usr/include/spdlog /usr/include/fmt "$OUT/include_first/"
cp -r /usr/include/CLI "$OUT/include/"
# static libraries and their headers
cp -r /usr/include/yaml-cpp "$OUT/include/"
cp /usr/include/jpeglib.h /usr/include/jerror.h /usr/include/jmorecfg.h "/usr/include/$MA/jconfig.h" "$OUT/include/"
cp /usr/include/libpng16/png.h /usr/include/libpng16/pngconf.h /usr/include/libpng16/pnglibconf.h "$OUT/include/"
cp /usr/include/zlib.h "/usr/include/$MA/zconf.h" "$OUT/include/" 2>/dev/null || cp /usr/include/libpng16/png.h /usr/include/libpng16/pngconf.h /usr/include/libpng16/pnglibconf.h "$OUT/include/"
cp /usr/include/zlib.h /usr/include/zconf.h "$OUT/include/"
cp -r /usr/include/gtest "$OUT/include/"
for l in libyaml-cpp.a libjpeg.a libpng16.a libz.a libgtest.a; do cp "$LIB/$l" "$OUT/lib/"; done

cat > "$OUT/README.txt" <<EOT
SparseWorld offline dependency prefix, packed $(date -u +%Y-%m-%dT%H:%MZ) on $(. /etc/os-release; echo "$PRETTY_NAME")
from Debian packages: $(dpkg-query -W -f='${Package} ${Version}; ' libeigen3-dev libspdlog-dev libfmt-dev libcli11-dev libyaml-cpp-dev libjpeg62-turbo-dev libpng-dev zlib1g-dev libgtest-dev 2>/dev/null)
Use: cmake -DSW_OFFLINE_DEPS=<this folder> ... (scripts/build_gpu.sh does this)
EOT
du -sh "$OUT"
size_kb=$(du -sk "$OUT" | cut -f1)
if [ "$size_kb" -gt 20480 ]; then echo "pack_offline_deps: $OUT is ${size_kb} KB, over the 20 MB budget" >&2; exit 1; fi
