#!/usr/bin/env python3
"""scripts/check_layers.py on planted source trees: a clean one passes; an include against the area graph (in src/
and in tests/), and an over-long function are each found and named."""
import os
import subprocess
import sys
import tempfile

SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts", "check_layers.py")

CMAKE = """set(SW_AREA_DEPS_core "")
set(SW_AREA_DEPS_io "sw_core")
set(SW_AREA_DEPS_models "sw_io")
set(SW_AREA_DEPS_train "sw_models")
set(SW_AREAS core io models train)
"""
TESTS_CMAKE = 'set(SW_TEST_EXTRA_LIBS_io sw_core)\n'


def body(n):
    return "int f(int x) {\n" + "".join(f"  x += {i};\n" for i in range(n)) + "  return x;\n}\n"


CLEAN = {
    "CMakeLists.txt": CMAKE,
    "tests/CMakeLists.txt": TESTS_CMAKE,
    "src/core/a.h": "#pragma once\nint a();\n",
    "src/io/b.h": '#pragma once\n#include "core/a.h"\n',
    "src/models/m.cpp": '#include "io/b.h"\n#include "core/a.h"\n#include <vector>\n' + body(20),
    "src/train/t.cpp": '#include "models/m.h"\n#include "core/a.h"\n' + body(100),
    "src/models/m.h": "#pragma once\n",
    "src/cli/main.cpp": '#include "train/t.h"\n#include "models/m.h"\n',
    "src/train/t.h": "#pragma once\n",
    "tests/train/test_t.cpp": '#include "train/t.h"\n#include "models/m.h"\n#include "train/fixtures.h"\n',
    "tests/train/fixtures.h": "#pragma once\n",
    # a string and a comment with braces and a lambda do not confuse the function measure
    "src/io/c.cpp": 'const char* s = "{{{";  // }\nstruct S {\n  int g() { return 1; }\n};\n'
                    'void h() {\n  auto l = [] { return 2; };\n  (void)l;\n}\n',
}


def run(files, extra=()):
    with tempfile.TemporaryDirectory() as root:
        for rel, text in files.items():
            path = os.path.join(root, rel)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "w", encoding="utf-8") as f:
                f.write(text)
        r = subprocess.run([sys.executable, SCRIPT, "--root", root, *extra], capture_output=True, text=True)
        return r.returncode, r.stdout


def main():
    failures = []

    def expect(name, files, rc, needles=(), extra=()):
        got_rc, out = run(files, extra)
        if got_rc != rc or any(n not in out for n in needles):
            failures.append(f"{name}: rc {got_rc} (want {rc}), output:\n{out}")

    expect("clean tree", CLEAN, 0)
    expect("core includes an area above it", {**CLEAN, "src/core/x.cpp": '#include "io/b.h"\n'}, 1,
           ["src/core/x.cpp:1: includes io/b.h: area 'core' may use nothing"])
    expect("io includes train (two layers up)", {**CLEAN, "src/io/y.h": '#pragma once\n\n#include "train/t.h"\n'}, 1,
           ["src/io/y.h:3: includes train/t.h: area 'io' may use core"])
    expect("a test includes a header its area does not reach",
           {**CLEAN, "tests/io/test_b.cpp": '#include "io/b.h"\n#include "models/m.h"\n'}, 1,
           ["tests/io/test_b.cpp:2: includes models/m.h"])
    expect("a function over the limit", {**CLEAN, "src/models/long.cpp": body(130)}, 1,
           ["src/models/long.cpp:1: function f has 133 lines (limit 120"])
    expect("the limit is an option", CLEAN, 1, ["src/train/t.cpp:3: function f has 103 lines (limit 90"],
           ["--max-lines", "90"])
    expect("the listing", CLEAN, 0, ["  103 src/train/t.cpp:3 f"], ["--list-functions", "50"])

    for f in failures:
        print("FAIL", f)
    print(f"test_check_layers: {7 - len(failures)}/7 cases passed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
