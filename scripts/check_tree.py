#!/usr/bin/env python3
"""Checks two properties of the library crates that reviews keep asking for:

1. No module cycles: within each crate, no two top-level modules depend on each other, directly
   or through others; and within each module folder, no two sibling submodules do. A
   dependency is a `crate::a::...` (or, in a submodule, `super::b::...`) path in code, comments
   and doc links excluded.
2. No long functions: no `fn` outside test code longer than LIMIT lines (default 100), counted
   from its signature to its closing brace.

    python3 scripts/check_tree.py [--limit N] [CRATE_DIR ...]

With no CRATE_DIR, every crate under crates/ except the command line's (its subcommands are
leaves). Prints what it finds; exit status 1 on any cycle or long function. Standard library
only; it reads rustfmt-formatted code (one item per line), which is what `cargo fmt` keeps.
"""
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def strip_comments(text):
    """The code of a file with comments, string contents and char literals blanked out
    (line structure kept)."""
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
        elif c == '"' or (c == "r" and re.match(r'r#*"', text[i:i + 8] or "")
                          and not (i > 0 and (text[i - 1].isalnum() or text[i - 1] == "_"))):
            m = re.match(r'r(#*)"', text[i:])
            if m:
                end = '"' + m.group(1)
                j = text.find(end, i + len(m.group(0)))
                j = n if j < 0 else j + len(end)
            else:
                j = i + 1
                while j < n and text[j] != '"':
                    j += 2 if text[j] == "\\" else 1
                j += 1
            out.append('""' + "\n" * text.count("\n", i, j))
            i = j
        elif c == "'" and re.match(r"'(\\.|[^\\'])'", text[i:i + 4] or ""):
            m = re.match(r"'(\\[^']*|[^\\'])'", text[i:])
            i += len(m.group(0)) if m else 1
            out.append("' '")
        else:
            out.append(c)
            i += 1
    return "".join(out)


def test_start(code_lines):
    """Index of the first line of test-only code (`#[cfg(test)]`), or len()."""
    for k, line in enumerate(code_lines):
        if line.strip().startswith("#[cfg(test)]"):
            return k
    return len(code_lines)


def rust_files(src):
    for dirpath, _, files in os.walk(src):
        for f in sorted(files):
            if f.endswith(".rs"):
                yield os.path.join(dirpath, f)


def module_of(src, path):
    """The module path of a file, as a tuple: src/a/b.rs -> (a, b); src/a/mod.rs -> (a,)."""
    rel = os.path.relpath(path, src)[:-3].split(os.sep)
    if rel[-1] in ("mod", "lib", "main"):
        rel = rel[:-1]
    return tuple(rel)


PATH = re.compile(r"\b(crate|super)((?:::\w+)+|::\{)")


def references(code, here):
    """Module paths (tuples) that `code`, in module `here`, refers to."""
    refs = set()
    for m in PATH.finditer(code):
        base = () if m.group(1) == "crate" else here[:-1]
        rest = m.group(2)
        if rest == "::{":
            # `crate::{a, b::c}`: each item of the group.
            close = code.find("}", m.end())
            for item in code[m.end():close].split(","):
                parts = [p for p in item.strip().split("::") if re.fullmatch(r"\w+", p)]
                if parts:
                    refs.add(base + tuple(parts))
            continue
        parts = [p for p in rest.split("::") if p]
        if parts and parts[-1] == "":
            parts.pop()
        refs.add(base + tuple(parts))
        # `use crate::a::{b, c}` names submodules of a.
        tail = code[m.end():m.end() + 3]
        if tail.startswith("::{"):
            close = code.find("}", m.end())
            for item in code[m.end() + 3:close].split(","):
                sub = item.strip().split("::")[0].strip()
                if re.fullmatch(r"\w+", sub or ""):
                    refs.add(base + tuple(parts) + (sub,))
    return refs


def strongly_connected(nodes, edges):
    """Tarjan's algorithm; the components with more than one node."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return out


def cycles(crate):
    src = os.path.join(crate, "src")
    modules, code_of = set(), {}
    for f in rust_files(src):
        mod = module_of(src, f)
        lines = strip_comments(open(f, encoding="utf-8").read()).split("\n")
        code_of[mod] = "\n".join(lines[:test_start(lines)])
        modules.add(mod)

    def resolve(path):
        """The longest prefix of `path` that is a module file."""
        for k in range(len(path), 0, -1):
            if path[:k] in modules:
                return path[:k]
        return None

    found = []
    # Top-level modules, then the sibling submodules of each folder.
    groups = {(): sorted({m[:1] for m in modules if m})}
    for m in modules:
        if len(m) >= 2:
            groups.setdefault(m[:-1], set()).add(m)
    for parent, members in sorted(groups.items()):
        members = set(members)
        depth = len(parent) + 1
        edges = {}
        for mod, code in code_of.items():
            if len(mod) < depth or mod[:len(parent)] != parent:
                continue
            a = mod[:depth]
            for ref in references(code, mod):
                target = resolve(ref)
                if target is None or len(target) < depth or target[:len(parent)] != parent:
                    continue
                b = target[:depth]
                if a != b and a in members and b in members:
                    edges.setdefault(a, set()).add(b)
        for comp in strongly_connected(members, edges):
            found.append("%s: module cycle among %s" % (
                os.path.basename(crate), ", ".join("::".join(c) for c in comp)))
    return found


FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?(extern\s+\"C\"\s+)?fn\s+(\w+)")


def long_functions(crate, limit):
    found = []
    for f in rust_files(os.path.join(crate, "src")):
        code = strip_comments(open(f, encoding="utf-8").read()).split("\n")
        end = test_start(code)
        k = 0
        while k < end:
            m = FN.match(code[k])
            if not m:
                k += 1
                continue
            depth, opened, j = 0, False, k
            while j < len(code):
                for ch in code[j]:
                    if ch == "{":
                        depth += 1
                        opened = True
                    elif ch == "}":
                        depth -= 1
                if opened and depth <= 0:
                    break
                if not opened and code[j].rstrip().endswith(";"):
                    break  # a declaration without a body
                j += 1
            length = j - k + 1
            if opened and length > limit:
                found.append("%s:%d: fn %s is %d lines (limit %d)" % (
                    os.path.relpath(f, ROOT), k + 1, m.group(7), length, limit))
            k += 1
    return found


def main(argv):
    limit = 100
    if "--limit" in argv:
        i = argv.index("--limit")
        limit = int(argv[i + 1])
        argv = argv[:i] + argv[i + 2:]
    crates = argv or [os.path.join(ROOT, "crates", c)
                      for c in sorted(os.listdir(os.path.join(ROOT, "crates")))
                      if c != "surfgrasp-cli"
                      and os.path.isfile(os.path.join(ROOT, "crates", c, "Cargo.toml"))]
    problems = []
    for c in crates:
        problems += cycles(c)
        problems += long_functions(c, limit)
    for p in problems:
        print(p)
    print("%d crate(s) checked: %d problem(s)" % (len(crates), len(problems)))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
