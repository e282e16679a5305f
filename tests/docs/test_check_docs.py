#!/usr/bin/env python3
"""scripts/check_docs.py and scripts/doc_commands.py on planted repositories: a clean one passes, each kind of defect
is found and named."""
import os
import subprocess
import sys
import tempfile

SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts", "check_docs.py")
RUNNER = os.path.join(os.path.dirname(SCRIPT), "doc_commands.py")
RUN_TIMEOUT = [[]]  # extra arguments of the next runner call


def run(files, runner=False):
    with tempfile.TemporaryDirectory() as root:
        os.makedirs(os.path.join(root, "docs"))
        for rel, text in files.items():
            path = os.path.join(root, rel)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "w", encoding="utf-8") as f:
                f.write(text)
        if runner:  # the documented commands, with a stand-in program and no training fixtures
            cmd = [sys.executable, RUNNER, "--root", root, "--bin", "/bin/true", "--no-fixtures", "--shared", ""]
            cmd += RUN_TIMEOUT[0]
        else:
            cmd = [sys.executable, SCRIPT, "--root", root]
        r = subprocess.run(cmd, capture_output=True, text=True)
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
    # doc_commands.py: blocks run in order in one sandbox, optional '[--x ...]' parts are dropped, markers are obeyed
    fence = "```"
    runs = {"README.md": "# Tool\n"}
    runs["docs/a.md"] = (f"<!-- doc-run: setup -->\n{fence}bash\necho world > made.txt\n{fence}\n\n"
                         f"{fence}bash\ngrep -q world made.txt\nbash -c 'exit $#' _ [--opt v] [--flag]\n{fence}\n\n"
                         f"<!-- doc-run: starts 1 -->\n{fence}bash\nsleep 30\n{fence}\n\n"
                         f"<!-- doc-run: gpu -->\n{fence}bash\nfalse\n{fence}\n\n"
                         f"<!-- doc-run: skip needs a dataset -->\n{fence}bash\nfalse\n{fence}\n\n"
                         f"<!-- doc-run: synopsis -->\n{fence}\nsparseworld eval --config C\n{fence}\n\n"
                         f"{fence}\ntree/\n  not a command\n{fence}\n")
    rc, out = run(runs, runner=True)
    n_cases = len(cases) + 1
    if rc != 0:
        failures.append(f"doc_commands, clean: exit {rc}:\n{out}")
    for want in ("ok", "started", "skipped: needs a CUDA device", "skipped: needs a dataset", "not run: usage"):
        n_cases += 1
        if want not in out:
            failures.append(f"doc_commands, clean: expected {want!r} in:\n{out}")
    bad = {
        "failing command": (f"{fence}bash\necho fine\nls no-such-file\n{fence}\n", "docs/b.md:3: rc=2"),
        "a hang without 'starts'": (f"{fence}bash\nsleep 30\n{fence}\n", "timeout"),
        "unknown marker": (f"<!-- doc-run: later -->\n{fence}bash\ntrue\n{fence}\n", "unknown doc-run marker 'later'"),
        "skip without reason": (f"<!-- doc-run: skip -->\n{fence}bash\ntrue\n{fence}\n", "needs a reason"),
        "starts without seconds": (f"<!-- doc-run: starts -->\n{fence}bash\ntrue\n{fence}\n", "needs the seconds"),
    }
    for name, (text, expect) in bad.items():
        n_cases += 1
        planted = {"README.md": "# Tool\n", "docs/b.md": text}
        if name == "a hang without 'starts'":
            RUN_TIMEOUT[0] = ["--timeout", "2"]
        rc, out = run(planted, runner=True)
        RUN_TIMEOUT[0] = []
        if rc != 1 or expect not in out:
            failures.append(f"doc_commands, {name}: exit {rc}, expected {expect!r}, got:\n{out}")
    for f in failures:
        print("FAIL:", f)
    print(f"test_check_docs: {n_cases - len(failures)} of {n_cases} passed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
