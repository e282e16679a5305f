#!/usr/bin/env python3
"""Runs the commands of README.md and docs/*.md against a small synthetic world (docs/development.md, "The docs check").

  python3 scripts/doc_commands.py --bin build/sparseworld [--root .] [--sandbox DIR] [--list] [--only FILE]

--sandbox DIR keeps the sandbox; a second run in the same DIR reuses its world and fixtures.

Every command block of the docs (a ```bash block, or an unlabelled block whose lines start with a command) is run
line by line (a trailing '\\' continues a line) with bash, in a sandbox folder laid out like a clone after the demo:
the repository's configs/, scripts/ and examples/, build/sparseworld and `sparseworld` on PATH, the synthetic world of
the block marked `setup` in data/synth, and in work_dirs/tiny a 2-step training run of configs/tiny.yaml and a 2-step
backbone pretraining (so that the commands that read a checkpoint, a metrics log or backbone weights find one).
Blocks run in the order README.md, then docs/*.md by name, each line after the one before, in the same sandbox.
Optional parts of a usage line, ` [--option ...]`, are dropped before it runs.

A marker comment on the line before the block's fence says when a block is not run as it stands:
  <!-- doc-run: setup -->          run first, before the fixtures (the command that makes the sandbox's world)
  <!-- doc-run: starts N -->       long-running (a training, a benchmark): passes when it exits 0 or is still
                                   running after N seconds; it is then stopped with SIGTERM, as by a user's Ctrl-C
  <!-- doc-run: synopsis -->       a usage line with placeholders (C, K, DIR): scripts/check_docs.py checks that its
                                   subcommand and options exist; not run
  <!-- doc-run: real-data -->      needs the real nuScenes fixtures: run when $SW_SHARED_DIR/realdata exists
                                   (--shared, or the SW_SHARED_DIR environment variable), else skipped
  <!-- doc-run: gpu -->            needs a CUDA device or the GPU host's build: skipped here
  <!-- doc-run: skip REASON -->    not run, for the reason given (printed in the summary)

Exit status 0 when every command that ran passed; 1 with one finding per failure (file:line, exit status, the last
lines of its output). A command that fails, or runs past --timeout without a `starts` marker, is a failure.
"""
import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

MARKER = re.compile(r"^\s*<!--\s*doc-run:\s*(\S+)\s*(.*?)\s*-->\s*$")
KINDS = ("setup", "starts", "synopsis", "real-data", "gpu", "skip")
# an unlabelled block is a command block when one of its lines starts with one of these
COMMAND_START = re.compile(r"^\s*(?:[A-Z_]+=\S*\s+)*(?:nice\s|\./scripts/|scripts/|build/sparseworld\b|sparseworld\b|"
                           r"python3?\b|/usr/bin/python3\b|cmake\b|ninja\b|torchrun\b|ctest\b)")
OPTIONAL = re.compile(r"\s\[--?[^\[\]]*\]")


class Block:
    def __init__(self, rel, line, kind, arg, commands):
        self.rel, self.line, self.kind, self.arg, self.commands = rel, line, kind, arg, commands


def doc_files(root):
    out = ["README.md"]
    out += sorted(os.path.join("docs", f) for f in os.listdir(os.path.join(root, "docs")) if f.endswith(".md"))
    return out


def blocks_of(root, rel, findings):
    """The command blocks of one Markdown file, with their markers; malformed markers are findings."""
    out = []
    lines = open(os.path.join(root, rel), encoding="utf-8").read().split("\n")
    i = 0
    while i < len(lines):
        s = lines[i].strip()
        if not s.startswith("```"):
            i += 1
            continue
        lang, start = s[3:].strip(), i + 1
        j = i + 1
        while j < len(lines) and not lines[j].strip().startswith("```"):
            j += 1
        body = lines[i + 1:j]
        k = i - 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        m = MARKER.match(lines[k]) if k >= 0 else None
        kind, arg = ("run", "")
        if m:
            kind, arg = m.group(1), m.group(2)
            if kind not in KINDS:
                findings.append(f"{rel}:{k + 1}: unknown doc-run marker '{kind}' (one of {', '.join(KINDS)})")
            elif kind == "starts" and not arg.isdigit():
                findings.append(f"{rel}:{k + 1}: 'doc-run: starts' needs the seconds after which it counts as started")
            elif kind == "skip" and not arg:
                findings.append(f"{rel}:{k + 1}: 'doc-run: skip' needs a reason")
        is_commands = lang in ("bash", "sh") or (lang == "" and any(COMMAND_START.match(b) for b in body))
        if is_commands:
            commands, pending, first = [], "", 0
            for no, b in enumerate(body, start + 1):
                t = b.strip()
                if not pending and (not t or t.startswith("#")):
                    continue
                if not pending:
                    first = no
                piece = t[:-1].rstrip() if t.endswith("\\") else t
                pending = f"{pending} {piece}" if pending else piece
                if t.endswith("\\"):
                    continue
                commands.append((first, pending))
                pending = ""
            out.append(Block(rel, start, kind, arg, commands))
        elif m:
            findings.append(f"{rel}:{k + 1}: doc-run marker before a block that holds no commands")
        i = j + 1
    return out


def runnable(cmd):
    """The usage line without its optional parts ` [--option ...]` (repeated: brackets may nest)."""
    prev = None
    while prev != cmd:
        prev, cmd = cmd, OPTIONAL.sub("", cmd)
    return cmd


def run(cmd, cwd, env, log, limit, starts):
    """(status, seconds): status 'ok', 'started' (still running after `starts` s, then stopped) or 'rc=N'/'timeout'."""
    t0 = time.time()
    with open(log, "w") as f:
        f.write(f"$ {cmd}\n")
        f.flush()
        p = subprocess.Popen(["bash", "-c", cmd], cwd=cwd, env=env, stdout=f, stderr=subprocess.STDOUT,
                             start_new_session=True)
        try:
            rc = p.wait(timeout=starts if starts else limit)
            return ("ok" if rc == 0 else f"rc={rc}"), time.time() - t0
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGTERM)
            try:
                p.wait(timeout=120)  # a training writes its checkpoint before it exits
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
                return "did not stop within 120 s of SIGTERM", time.time() - t0
            return ("started" if starts else "timeout"), time.time() - t0


def tail(path, n=12):
    with open(path, errors="replace") as f:
        return "".join(f.readlines()[-n:])


def make_sandbox(root, binary, sandbox):
    for d in ("configs", "scripts", "examples"):
        link = os.path.join(sandbox, d)
        if not os.path.lexists(link):
            os.symlink(os.path.join(root, d), link)
    for d in ("build", "bin"):
        os.makedirs(os.path.join(sandbox, d), exist_ok=True)
        link = os.path.join(sandbox, d, "sparseworld")
        if not os.path.lexists(link):
            os.symlink(os.path.abspath(binary), link)


FIXTURES = [
    # a checkpoint, metrics.jsonl and TensorBoard events of configs/tiny.yaml in work_dirs/tiny
    "sparseworld train --config configs/tiny.yaml --set train.epochs=1 --set train.max_iters_per_epoch=2",
    # backbone weights for model.backbone.pretrained
    "sparseworld pretrain-backbone --config configs/tiny.yaml --steps 2 --batch 2 --eval-images 4 "
    "--out work_dirs/tiny/backbone_seg.pt",
]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--root", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    ap.add_argument("--bin", required=False, default="", help="the sparseworld program")
    ap.add_argument("--shared", default=os.environ.get("SW_SHARED_DIR", ""),
                    help="folder holding realdata/ (the real-data blocks run when it exists)")
    ap.add_argument("--sandbox", default="", help="run in this folder and keep it (default: a temporary one)")
    ap.add_argument("--timeout", type=int, default=300, help="seconds a command without a 'starts' marker may take")
    ap.add_argument("--only", default="", help="run only the blocks of this file (README.md, docs/x.md)")
    ap.add_argument("--no-fixtures", action="store_true", help="no training/pretraining fixtures (tests of this script)")
    ap.add_argument("--list", action="store_true", help="list the blocks and what would happen to them; run nothing")
    a = ap.parse_args()
    root = os.path.abspath(a.root)
    findings, blocks = [], []
    for rel in doc_files(root):
        blocks += blocks_of(root, rel, findings)
    real = bool(a.shared) and os.path.isdir(os.path.join(a.shared, "realdata"))

    def fate(b):
        if b.kind == "real-data" and not real:
            return "skipped: needs the real-data fixtures ($SW_SHARED_DIR/realdata)"
        if b.kind == "gpu":
            return "skipped: needs a CUDA device"
        if b.kind == "skip":
            return "skipped: " + b.arg
        if b.kind == "synopsis":
            return "not run: usage with placeholders (names and options checked by check_docs.py)"
        if a.only and b.rel != a.only and b.kind != "setup":
            return "skipped: --only"
        return ""

    if a.list:
        for b in blocks:
            print(f"{b.rel}:{b.line}: {b.kind}{' ' + b.arg if b.arg else ''}: {len(b.commands)} command(s)"
                  f"{'; ' + fate(b) if fate(b) else ''}")
        for f in findings:
            print(f)
        return 1 if findings else 0
    if findings:
        for f in findings:
            print(f)
        return 1
    if not a.bin or not os.access(a.bin, os.X_OK):
        print(f"doc_commands: --bin '{a.bin}' is not an executable sparseworld program", file=sys.stderr)
        return 2
    sandbox = a.sandbox or tempfile.mkdtemp(prefix="sw_doc_commands_")
    os.makedirs(sandbox, exist_ok=True)
    logs = os.path.join(sandbox, "doc_logs")
    os.makedirs(logs, exist_ok=True)
    make_sandbox(root, a.bin, sandbox)
    env = dict(os.environ)
    env["PATH"] = os.path.join(sandbox, "bin") + os.pathsep + env.get("PATH", "")
    if real:
        env["SW_SHARED_DIR"] = os.path.abspath(a.shared)
    n_run = n_started = n_skipped = 0
    t_start = time.time()

    def execute(where, cmd, starts):
        nonlocal n_run, n_started
        log = os.path.join(logs, f"{len([f for f in os.listdir(logs) if f.endswith('.log')]):03d}.log")
        status, secs = run(runnable(cmd), sandbox, env, log, a.timeout, starts)
        print(f"{where}: {status} ({secs:.0f} s): {cmd[:110]}", flush=True)
        if status == "started":
            n_started += 1
        elif status == "ok":
            n_run += 1
        else:
            findings.append(f"{where}: {status} after {secs:.0f} s: {cmd}\n{tail(log)}")
        return status

    done_mark = os.path.join(sandbox, "doc_logs", "setup_done")
    if os.path.exists(done_mark):  # a kept --sandbox: the world and the fixtures are there
        print(f"doc_commands: reusing the world and fixtures of {sandbox}")
    else:
        for b in (b for b in blocks if b.kind == "setup"):
            for no, cmd in b.commands:
                execute(f"{b.rel}:{no}", cmd, 0)
        for i, cmd in enumerate([] if a.no_fixtures else FIXTURES):
            execute(f"fixture {i + 1}", cmd, 0)
        if not findings:
            open(done_mark, "w").close()
    for b in blocks:
        if b.kind == "setup":
            continue
        why = fate(b)
        if why:
            n_skipped += len(b.commands)
            print(f"{b.rel}:{b.line}: {len(b.commands)} command(s) {why}")
            continue
        starts = int(b.arg) if b.kind == "starts" else 0
        for no, cmd in b.commands:
            execute(f"{b.rel}:{no}", cmd, starts)
    for f in findings:
        print(f)
    print(f"doc_commands: {n_run} passed, {n_started} started and stopped, {n_skipped} not run, "
          f"{len(findings)} failed, {time.time() - t_start:.0f} s; sandbox {sandbox}", file=sys.stderr)
    if not a.sandbox and not findings:
        shutil.rmtree(sandbox, ignore_errors=True)
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
