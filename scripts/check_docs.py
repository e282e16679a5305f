#!/usr/bin/env python3
"""Checks that the repository's documentation can be followed from a clone (docs/development.md, "The docs check").

  python3 scripts/check_docs.py [--bin build/sparseworld] [--root .]

1. Links: every relative Markdown link in README.md, CHANGELOG.md and docs/*.md names a file inside the repository
   that exists, and a '#anchor' names a heading of that file (GitHub's anchor rule). No text anywhere in the docs,
   src/, scripts/, configs/, tests/ or examples/ points into ../shared (the developers' specifications and fixtures
   live outside the repository; only tests/ may name ../shared, where they look for the real-data fixtures).
2. No history narrative: numbered work periods ("session 4", "Session 9") in the same files, and in the help texts
   of every subcommand; no citation of the external specifications by section ("model-spec 4.2", "spec 6.1"):
   docs/model.md and docs/data-eval.md carry the same section numbers and are what the code cites.
3. Commands: every `sparseworld SUBCOMMAND ...` line of a bash block in README.md and docs/*.md names a
   subcommand that exists, and every --option on it is one that subcommand's --help lists (with --bin only).
   Options of nested subcommands (`data check`, `tass assign`, ...) are looked up on the nested command.

Exit status 0 when clean; 1 with one line per finding (file:line: what).
"""
import argparse
import os
import re
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import doc_commands  # noqa: E402  (the one parser of the docs' command blocks)

DOC_GLOBS = ["README.md", "CHANGELOG.md"]
TEXT_DIRS = ["docs", "src", "scripts", "configs", "tests", "examples", ".ci"]
TEXT_EXT = (".md", ".h", ".cpp", ".cu", ".cuh", ".py", ".sh", ".yaml", ".yml", ".txt", ".cmake", "")
NARRATIVE = re.compile(r"\b[Ss]ession[- ]\d+\b|\bwork period \d+\b")
SHARED = re.compile(r"\.\./shared\b|/shared/docs/")
# citations of the external specifications by section; the repository's own docs/model.md and docs/data-eval.md keep
# their section numbers, so a comment cites "docs/model.md §4.2" instead
SPEC_CITATION = re.compile(r"\b(?:model-spec|data-eval-spec)\b|(?<![\w/.-])spec(?:\.md)? ?§?\d")
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")
# this file names the patterns it looks for; the test of this script writes offending files on purpose
SELF = {os.path.join("scripts", "check_docs.py"), os.path.join("tests", "docs", "test_check_docs.py")}


def github_anchor(heading):
    """GitHub's anchor for a Markdown heading: lower case, punctuation dropped, spaces to '-'."""
    text = re.sub(r"`", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text, flags=re.UNICODE)
    return text.replace(" ", "-")


def anchors_of(path, cache={}):
    if path not in cache:
        seen, out = {}, set()
        in_code = False
        with open(path, encoding="utf-8") as f:
            for line in f:
                if line.lstrip().startswith("```"):
                    in_code = not in_code
                    continue
                m = re.match(r"#{1,6}\s+(.*?)\s*#*\s*$", line)
                if in_code or not m:
                    continue
                a = github_anchor(m.group(1))
                n = seen.get(a, 0)
                seen[a] = n + 1
                out.add(a if n == 0 else f"{a}-{n}")
        cache[path] = out
    return cache[path]


def doc_files(root):
    files = [f for f in DOC_GLOBS if os.path.exists(os.path.join(root, f))]
    for name in sorted(os.listdir(os.path.join(root, "docs"))):
        if name.endswith(".md"):
            files.append(os.path.join("docs", name))
    return files


def text_files(root):
    out = list(doc_files(root))
    for d in TEXT_DIRS:
        top = os.path.join(root, d)
        if not os.path.isdir(top):
            continue
        for base, dirs, names in os.walk(top):
            dirs[:] = [x for x in dirs if not x.startswith(".") or base == root]
            for n in names:
                rel = os.path.relpath(os.path.join(base, n), root)
                if rel.endswith(TEXT_EXT) and rel not in out and os.path.splitext(n)[1] in TEXT_EXT:
                    out.append(rel)
    return out


def check_links(root, findings):
    for rel in doc_files(root):
        path = os.path.join(root, rel)
        in_code = False
        with open(path, encoding="utf-8") as f:
            for no, line in enumerate(f, 1):
                if line.lstrip().startswith("```"):
                    in_code = not in_code
                if in_code:
                    continue
                for m in LINK.finditer(line):
                    target = m.group(1) or m.group(2)
                    if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
                        continue
                    file_part, _, anchor = target.partition("#")
                    dest = path if not file_part else os.path.normpath(os.path.join(os.path.dirname(path), file_part))
                    if os.path.relpath(dest, root).startswith(".."):
                        findings.append(f"{rel}:{no}: link '{target}' leaves the repository")
                        continue
                    if not os.path.exists(dest):
                        findings.append(f"{rel}:{no}: link '{target}': no such file")
                        continue
                    if anchor and dest.endswith(".md") and anchor not in anchors_of(dest):
                        findings.append(f"{rel}:{no}: link '{target}': no heading with anchor '#{anchor}'")


def check_text(root, findings):
    for rel in text_files(root):
        if rel in SELF:
            continue
        try:
            with open(os.path.join(root, rel), encoding="utf-8") as f:
                lines = f.readlines()
        except (UnicodeDecodeError, OSError):
            continue
        for no, line in enumerate(lines, 1):
            if NARRATIVE.search(line):
                findings.append(f"{rel}:{no}: history narrative: {line.strip()[:100]}")
            if SPEC_CITATION.search(line):
                findings.append(f"{rel}:{no}: cites the external specification (cite docs/model.md or "
                                f"docs/data-eval.md): {line.strip()[:100]}")
            if SHARED.search(line) and not rel.startswith("tests" + os.sep):  # tests locate the fixtures there
                findings.append(f"{rel}:{no}: points outside the repository (../shared): {line.strip()[:100]}")


def help_text(binary, words, cache={}):
    key = tuple(words)
    if key not in cache:
        r = subprocess.run([binary, *words, "--help"], capture_output=True, text=True)
        cache[key] = (r.returncode, r.stdout + r.stderr)
    return cache[key]


def subcommands_of(text):
    out, in_sub = set(), False
    for line in text.splitlines():
        if line.startswith("Subcommands:"):
            in_sub = True
            continue
        if in_sub:
            m = re.match(r"\s{2}(\S+)\s", line + " ")
            if m:
                out.add(m.group(1))
            elif line.strip() and not line.startswith(" "):
                in_sub = False
    return out


def command_lines(root):
    """(file, line number, words after 'sparseworld') of every invocation in a command block (the blocks as
    doc_commands.py reads them: bash / sh blocks and unlabelled blocks that start with a command)."""
    for rel in doc_files(root):
        for block in doc_commands.blocks_of(root, rel, []):  # marker problems are doc_commands' findings
            for start, line in block.commands:
                cmd = line.split("#", 1)[0] if " #" in line else line
                for part in re.split(r"&&|\|\||;|\|", cmd):
                    words = part.split()
                    for i, w in enumerate(words):
                        # the program, not a path handed to an option (`--bin build/sparseworld`)
                        if (w.endswith("/sparseworld") or w == "sparseworld") and "=" not in w and \
                                not (i > 0 and words[i - 1].startswith("-")):
                            yield rel, start, words[i + 1:]
                            break


def check_commands(root, binary, findings):
    rc, top = help_text(binary, [])
    if rc != 0:
        findings.append(f"{binary} --help failed: {top[:200]}")
        return
    todo = list(command_lines(root))
    while todo:
        rel, no, words = todo.pop(0)
        if "--" in words:  # `sparseworld launch ... -- train ...`: the part after '--' is a command of its own
            cut = words.index("--")
            todo.insert(0, (rel, no, words[cut + 1:]))
            words = words[:cut]
        path = []
        rest = [w for w in words if not w.startswith("$(")]
        text = top
        while rest and not rest[0].startswith("-") and rest[0] in subcommands_of(text):
            path.append(rest.pop(0))
            text = help_text(binary, path)[1]
        if not path:
            first = words[0] if words else ""
            if first in ("--help", "-h", "--version", "", "...") or first.startswith(("$", "<", "[")):
                continue
            findings.append(f"{rel}:{no}: 'sparseworld {first}': no such subcommand")
            continue
        for w in rest:
            if not w.startswith("--") or w in ("--help", "--log-level", "--"):
                continue
            opt = w.split("=", 1)[0]
            if not re.search(r"(^|[\s,])" + re.escape(opt) + r"(\b|[\s=,])", text):
                findings.append(f"{rel}:{no}: 'sparseworld {' '.join(path)}' has no option {opt}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--root", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    ap.add_argument("--bin", default="", help="the sparseworld program: also check the documented commands")
    a = ap.parse_args()
    root = os.path.abspath(a.root)
    findings = []
    check_links(root, findings)
    check_text(root, findings)
    if a.bin:
        check_commands(root, a.bin, findings)
        rc, top = help_text(a.bin, [])
        for sub in sorted(subcommands_of(top)):
            _, text = help_text(a.bin, [sub])
            for line in text.splitlines():
                if NARRATIVE.search(line):
                    findings.append(f"sparseworld {sub} --help: history narrative: {line.strip()[:100]}")
                if SPEC_CITATION.search(line) or SHARED.search(line):
                    findings.append(f"sparseworld {sub} --help: cites the external specification: {line.strip()[:100]}")
    for f in findings:
        print(f)
    print(f"check_docs: {len(findings)} finding(s)", file=sys.stderr)
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
