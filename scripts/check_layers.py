#!/usr/bin/env python3
"""The code's layering and function sizes, checked against CMakeLists.txt (docs/architecture.md).

1. Includes follow the area graph: a file of src/<area>/ (and of tests/<area>/) includes headers of its own area
   and of the areas that CMakeLists.txt's SW_AREA_DEPS_<area> reach (transitively); tests/<area> also those that
   tests/CMakeLists.txt's SW_TEST_EXTRA_LIBS_<area> reach. `cli` may include every area.
2. No function body in src/ is longer than --max-lines (120), except the ones listed in LONG_FUNCTIONS below, each
   with its reason.

Usage: scripts/check_layers.py [--root DIR] [--max-lines N] [--list-functions N]
Exit status 0 when both hold; 1 with one line per finding otherwise.
"""
import argparse
import os
import re
import sys

# file -> function name -> why it stays longer than the limit
LONG_FUNCTIONS = {}

SOURCE_SUFFIXES = (".h", ".cpp", ".cu", ".cuh")
INCLUDE_RE = re.compile(r'^\s*#\s*include\s+"([^"]+)"')


def cmake_lists(text, prefix):
    """{name: [values]} of every set(<prefix><name> "a;b") in a CMake file."""
    out = {}
    for m in re.finditer(r'set\(\s*' + re.escape(prefix) + r'(\w+)\s+([^)]*)\)', text):
        values = m.group(2).replace('"', " ").replace(";", " ").split()
        out[m.group(1)] = [v for v in values if not v.startswith("$")]
    return out


def reach(deps, area):
    seen, todo = set(), [area]
    while todo:
        a = todo.pop()
        for d in deps.get(a, []):
            d = d[3:] if d.startswith("sw_") else d
            if d not in seen:
                seen.add(d)
                todo.append(d)
    return seen


def source_files(top):
    for root, dirs, files in os.walk(top):
        dirs.sort()
        for f in sorted(files):
            if f.endswith(SOURCE_SUFFIXES):
                yield os.path.join(root, f)


def check_includes(root):
    text = open(os.path.join(root, "CMakeLists.txt")).read()
    deps = cmake_lists(text, "SW_AREA_DEPS_")
    m = re.search(r"set\(SW_AREAS ([^)]*)\)", text)
    areas = m.group(1).split() if m else sorted(deps)
    extra = cmake_lists(open(os.path.join(root, "tests", "CMakeLists.txt")).read(), "SW_TEST_EXTRA_LIBS_")
    findings = []
    for kind in ("src", "tests"):
        base = os.path.join(root, kind)
        for path in source_files(base):
            rel = os.path.relpath(path, base)
            area = rel.split(os.sep)[0]
            if area not in areas and area != "cli":
                continue
            allowed = {area} | reach(deps, area)
            if kind == "tests":
                for lib in extra.get(area, []):
                    lib = lib[3:] if lib.startswith("sw_") else lib
                    allowed |= {lib} | reach(deps, lib)
            for n, line in enumerate(open(path, errors="replace"), 1):
                m = INCLUDE_RE.match(line)
                if not m:
                    continue
                target = m.group(1)
                head = target.split("/")[0]
                if head not in areas or not os.path.exists(os.path.join(root, "src", target)):
                    continue  # a test helper, a generated header or a system-style path
                if area != "cli" and head not in allowed:
                    findings.append(f"{kind}/{rel}:{n}: includes {target}: area '{area}' may use "
                                    f"{', '.join(sorted(allowed - {area})) or 'nothing'} (CMakeLists.txt SW_AREA_DEPS_{area})")
    return findings


def code_only(text):
    """The text with comments, string and character literals blanked (newlines kept)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("\n" * text.count("\n", i, j))
            i = j
        elif text.startswith('R"', i) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            k = text.find("(", i)
            delim = ")" + text[i + 2:k] + '"'
            j = text.find(delim, k)
            j = n if j < 0 else j + len(delim)
            out.append('""' + "\n" * text.count("\n", i, j))
            i = j
        elif c in "\"'":
            if c == "'" and i > 0 and text[i - 1].isalnum():  # a digit separator (1'000)
                i += 1
                continue
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            out.append(c + c)
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


SCOPE_RE = re.compile(r"\b(namespace|class|struct|union|enum)\b|extern\s*\"\"")
CONTROL_RE = re.compile(r"\b(if|for|while|switch|catch|do|else|try)\b")


def functions(path):
    """(name, first line, lines) of every function body at namespace or class scope."""
    text = code_only(open(path, errors="replace").read())
    stack = []  # kinds of the open braces: 'scope' (namespace, class, ...), 'fn', 'other'
    stmt, line, out = [], 1, []
    for c in text:
        if c == "\n":
            line += 1
        if c == "{":
            head = "".join(stmt).strip()
            at_scope = all(k == "scope" for k, *_ in stack)
            if at_scope and SCOPE_RE.search(head) and not re.search(r"\)\s*(const|noexcept|override|final|\s)*$", head):
                kind = "scope"
            elif at_scope and re.search(r"\)\s*(const|noexcept|override|final|mutable|->\s*[\w:<>,\s*&]+|\s)*$", head) \
                    and not CONTROL_RE.match(head) and not head.rstrip().endswith("="):
                kind = "fn"
            else:
                kind = "other"
            name = ""
            if kind == "fn":
                m = re.search(r"([~\w:]+(?:<[^<>]*>)?|operator\S+)\s*\([^()]*(?:\([^()]*\)[^()]*)*\)[^()]*$", head)
                name = m.group(1) if m else head[:40]
            stack.append((kind, line, name))
            stmt = []
        elif c == "}":
            if stack:
                kind, start, name = stack.pop()
                if kind == "fn":
                    out.append((name, start, line - start + 1))
            stmt = []
        elif c == ";":
            stmt = []
        else:
            stmt.append(c)
    return out


def check_functions(root, max_lines, list_over=0):
    findings, listing = [], []
    for path in source_files(os.path.join(root, "src")):
        rel = os.path.relpath(path, root)
        for name, start, n in functions(path):
            if list_over and n > list_over:
                listing.append((n, f"{rel}:{start} {name}"))
            if n > max_lines and name not in LONG_FUNCTIONS.get(rel, {}):
                findings.append(f"{rel}:{start}: function {name} has {n} lines (limit {max_lines}; split it, or "
                                f"list it in scripts/check_layers.py LONG_FUNCTIONS with the reason)")
    for rel, names in LONG_FUNCTIONS.items():
        for name in names:
            found = [n for fn, _, n in functions(os.path.join(root, rel))
                     if fn == name] if os.path.exists(os.path.join(root, rel)) else []
            if not found or max(found) <= max_lines:
                findings.append(f"scripts/check_layers.py: LONG_FUNCTIONS lists {rel} {name}, which is no longer "
                                f"over {max_lines} lines: remove the entry")
    return findings, sorted(listing, reverse=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--root", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    ap.add_argument("--max-lines", type=int, default=120)
    ap.add_argument("--list-functions", type=int, default=0, metavar="N",
                    help="also print every function longer than N lines")
    a = ap.parse_args()
    findings = check_includes(a.root)
    f2, listing = check_functions(a.root, a.max_lines, a.list_functions)
    for n, where in listing:
        print(f"{n:5d} {where}")
    for f in findings + f2:
        print(f)
    print(f"check_layers: {len(findings)} include finding(s), {len(f2)} function finding(s)", file=sys.stderr)
    return 1 if findings or f2 else 0


if __name__ == "__main__":
    sys.exit(main())
