#!/usr/bin/env python3
"""scripts/check_docs.py on planted repositories: a clean one passes, each kind of defect is found and named."""
import os
import subprocess
import sys
import tempfile

SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts", "check_docs.py")


def run(files):
    with tempfile.TemporaryDirectory() as root:
        os.makedirs(os.path.join(root, "docs"))
        for rel, text in files.items():
            path = os.path.join(root, rel)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "w", encoding="utf-8") as f:
                f.write(text)
        r = subprocess.run([sys.executable, SCRIPT, "--root", root], capture_output=True, text=True)
        return r.returncode, r.stdout


CLEAN = {
    "README.md": "# Tool\n\nSee [the guide](docs/guide.md#set-up-in-5-steps) and [below](#tool).\n",
    "docs/guide.md": "# Guide\n\n## Set up in 5 steps\n\nText citing docs/model.md §4.2.\n\n```bash\n[not a link](nowhere.md)  # links inside code blocks are not checked\n```\n",
    "src/a.cpp": "// docs/model.md §6.1: the point loss\nint a = 0;\n",
    "tests/t.cpp": "// fixtures in ../shared/realdata when present\n",
}


def main():
    failures = []
    rc, out = run(CLEAN)
    if rc != 0:
        failures.append(f"clean repository: exit {rc}, findings:\n{out}")
    cases = {
        "missing file": ({"README.md": "[x](docs/nope.md)\n"}, "README.md:1: link 'docs/nope.md': no such file"),
        "missing anchor": ({"README.md": "[x](docs/guide.md#gone)\n", "docs/guide.md": "# Guide\n"},
                           "no heading with anchor '#gone'"),
        "outside": ({"README.md": "[spec](../shared/docs/model-spec.md)\n"}, "leaves the repository"),
        "narrative": ({"docs/guide.md": "# Guide\n\nMeasured in session 9 on the VM.\n"},
                      "docs/guide.md:3: history narrative"),
        "spec citation": ({"src/a.h": "// model-spec 4.2: the sampler\n"}, "src/a.h:1: cites the external specification"),
        "bare spec": ({"src/b.h": "// the stamps (spec 7.3)\n"}, "src/b.h:1: cites the external specification"),
        "shared path in src": ({"src/c.h": "// see ../shared/docs/x.md\n"}, "src/c.h:1: points outside the repository"),
    }
    for name, (files, expect) in cases.items():
        planted = dict(CLEAN)
        planted.update(files)
        rc, out = run(planted)
        if rc != 1 or expect not in out:
            failures.append(f"{name}: exit {rc}, expected a finding containing {expect!r}, got:\n{out}")
    for f in failures:
        print("FAIL:", f)
    print(f"test_check_docs: {len(cases) + 1 - len(failures)} of {len(cases) + 1} passed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
