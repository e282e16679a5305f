#!/usr/bin/env bash
# Syntax-checks, on a CPU-only machine, the C++ that only a CUDA build compiles (the `#ifdef SW_WITH_CUDA` parts
# of the translation units below), against this machine's CUDA toolkit headers and LibTorch's c10/ATen CUDA
# headers, with the flags of an existing build's compile_commands.json. Catches compile errors before a scarce
# GPU-machine call; it does not replace the real CUDA build (LibTorch 1.13 headers here, 2.x there).
# Usage: scripts/check_cuda_glue.sh [BUILD_DIR (default ${SW_BUILD_DIR:-build})]; CUDA_INC overrides the header folder
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
B="$(cd "${1:-${SW_BUILD_DIR:-$ROOT/build}}" && pwd)"
# the toolkit's include folder: next to the real nvcc (PATH may hold a symlink or wrapper, e.g. /usr/local/bin/nvcc),
# else the usual install prefixes
if [ -z "${CUDA_INC:-}" ]; then
  for c in "$(dirname "$(readlink -f "$(command -v nvcc 2>/dev/null || echo /nonexistent)")")/../include" \
           "${CUDA_HOME:-/nonexistent}/include" /usr/local/cuda/include /usr/local/cuda-*/include /usr/include; do
    if [ -f "$c/cuda_runtime.h" ]; then CUDA_INC="$(cd "$c" && pwd)"; break; fi
  done
fi
CUDA_INC="${CUDA_INC:-/usr/local/cuda/include}"
# exit 3: this machine cannot run the check (scripts/test.sh then reports a skip); exit 1: a compile error
[ -f "$B/compile_commands.json" ] || { echo "check_cuda_glue: no $B/compile_commands.json (build first)" >&2; exit 3; }
[ -f "$CUDA_INC/cuda_runtime.h" ] || { echo "check_cuda_glue: no CUDA headers at $CUDA_INC (set CUDA_INC)" >&2; exit 3; }
# Debian's LibTorch ships c10/cuda without the generated cuda_cmake_macros.h: an empty stand-in
FAKE="$(mktemp -d)"
trap 'rm -rf "$FAKE"' EXIT
mkdir -p "$FAKE/c10/cuda/impl"
echo "#pragma once" > "$FAKE/c10/cuda/impl/cuda_cmake_macros.h"
fail=0
for f in $(grep -rl "SW_WITH_CUDA" "$ROOT/src" --include='*.cpp'); do
  cmd="$(python3 - "$B/compile_commands.json" "$f" <<'EOF'
import json, re, shlex, sys
entries = json.load(open(sys.argv[1]))
def includes(e, f):  # a unity build (SW_UNITY_BUILD) lists the batch file that #includes f, not f itself
    if "/Unity/" not in e["file"]:
        return False
    try:
        return '#include "%s"' % f in open(e["file"]).read()
    except OSError:
        return False
for e in entries:
    if e["file"] == sys.argv[2] or includes(e, sys.argv[2]):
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
