#!/usr/bin/env bash
# Syntax-checks, on a CPU-only machine, the C++ that only a CUDA build compiles (the `#ifdef SW_WITH_CUDA` parts
# of the translation units below), against this machine's CUDA toolkit headers and LibTorch's c10/ATen CUDA
# headers, with the flags of an existing build's compile_commands.json. Catches compile errors before a scarce
# GPU-machine call; it does not replace the real CUDA build (LibTorch 1.13 headers here, 2.x there).
# Usage: scripts/check_cuda_glue.sh [BUILD_DIR (default ${SW_BUILD_DIR:-build})]
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
B="$(cd "${1:-${SW_BUILD_DIR:-$ROOT/build}}" && pwd)"
CUDA_INC="${CUDA_INC:-$(dirname "$(command -v nvcc 2>/dev/null || echo /usr/local/cuda/bin/nvcc)")/../include}"
[ -f "$B/compile_commands.json" ] || { echo "check_cuda_glue: no $B/compile_commands.json (build first)" >&2; exit 2; }
[ -f "$CUDA_INC/cuda_runtime.h" ] || { echo "check_cuda_glue: no CUDA headers at $CUDA_INC (set CUDA_INC)" >&2; exit 2; }
# Debian's LibTorch ships c10/cuda without the generated cuda_cmake_macros.h: an empty stand-in
FAKE="$(mktemp -d)"
trap 'rm -rf "$FAKE"' EXIT
mkdir -p "$FAKE/c10/cuda/impl"
echo "#pragma once" > "$FAKE/c10/cuda/impl/cuda_cmake_macros.h"
fail=0
for f in $(grep -rl "SW_WITH_CUDA" "$ROOT/src" --include='*.cpp'); do
  cmd="$(python3 - "$B/compile_commands.json" "$f" <<'EOF'
import json, re, shlex, sys
for e in json.load(open(sys.argv[1])):
    if e["file"] == sys.argv[2]:
        a = shlex.split(e["command"])
        out = []
        skip = False
        for x in a:
            if skip:
                skip = False
                continue
            if x in ("-o", "-c", "-MF", "-MT", "-include"):
                skip = True
                continue
            if x == e["file"] or x in ("-MD", "-Winvalid-pch") or x.startswith("/usr/bin/ccache"):
                continue
            out.append(x)
        print(" ".join(shlex.quote(x) for x in out))
        break
EOF
)"
  if [ -z "$cmd" ]; then echo "check_cuda_glue: $f is not in compile_commands.json" >&2; fail=1; continue; fi
  (cd "$B" && eval "$cmd -fsyntax-only -DSW_WITH_CUDA=1 -I$FAKE -I$CUDA_INC -x c++ $f") \
    && echo "check_cuda_glue: ok   ${f#$ROOT/}" || { echo "check_cuda_glue: FAIL ${f#$ROOT/}"; fail=1; }
done
exit $fail
