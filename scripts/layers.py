#!/usr/bin/env python3
"""The import layering of src/, checked: the layers that src/lib.rs declares
and no circle among the files of any module.

Every path a file names (`use crate::...`, `crate::x::y` in code, `super::...`,
`uh1h_fit::...` in the binary), comments and strings left out, is resolved to
the file module it reaches.  Two checks:

1. Layers. The top-level modules' layers are read from the numbered list in
   src/lib.rs's doc comment (`//! 3. [`model`]: ...`): a module may name only
   itself and modules of lower layers.  The binary (src/main.rs, src/cli/)
   sits above every layer.
2. No circles. Within each module, the graph of its files (`fit/run.rs` names
   `fit/stats.rs`) has no cycle; nor has the graph of the top-level modules.

Exit 1 with each violation named (file, line, the path it names), 0 when the
house is clean.  `--graph` prints the top-level arrows too.
"""

import re
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "src"
BIN_ROOTS = {"main", "cli"}


def strip_comments_and_strings(text):
    """The code of a Rust file with comments and string/char literals blanked
    (newlines kept, so that line numbers hold)."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            i = j
            continue
        if text.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if text.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif text.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            out.append("\n" * text.count("\n", i, j))
            i = j
            continue
        m = re.match(r'r(#*)"', text[i:i + 20])
        if m and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            end = '"' + m.group(1)
            j = text.find(end, i + len(m.group(0)))
            j = n if j < 0 else j + len(end)
            out.append("\n" * text.count("\n", i, j))
            i = j
            continue
        if c == '"' or (c == "b" and text.startswith('b"', i)):
            j = i + (2 if c == "b" else 1)
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append("\n" * text.count("\n", i, j + 1))
            i = j + 1
            continue
        if c == "'":
            # a char literal ('a', '\n', '\u{..}'), not a lifetime
            m = re.match(r"'(\\u\{[0-9a-fA-F]+\}|\\.|[^\\'])'", text[i:i + 12])
            if m:
                i += len(m.group(0))
                continue
        out.append(c)
        i += 1
    return "".join(out)


def module_of(path):
    """The module path of a source file: src/fit/filter/mod.rs -> [fit, filter]."""
    rel = path.relative_to(SRC).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "mod" or parts == ["lib"]:
        parts = parts[:-1]
    return parts


def file_of(modpath, files):
    """The file module the longest prefix of `modpath` names."""
    for k in range(len(modpath), 0, -1):
        key = tuple(modpath[:k])
        if key in files:
            return key
    return None


IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


def use_paths(code, start):
    """The paths of the use tree starting at `start` (just after a root such
    as `crate`), as lists of segments."""
    out = []

    def tree(i, prefix):
        while True:
            m = re.match(r"\s*::\s*", code[i:])
            if not m:
                out.append(prefix)
                return i
            i += m.end()
            if code[i:i + 1] == "{":
                i += 1
                while True:
                    m = re.match(r"\s*", code[i:])
                    i += m.end()
                    if code[i:i + 1] == "}":
                        return i + 1
                    m = re.match(IDENT, code[i:])
                    if not m:
                        if code[i:i + 1] == "*":
                            out.append(prefix)
                            i += 1
                        else:
                            return i
                    else:
                        seg = m.group(0)
                        i = tree(i + m.end(), prefix + [seg])
                    m = re.match(r"\s*(as\s+" + IDENT + r")?\s*,?", code[i:])
                    i += m.end()
            m = re.match(IDENT, code[i:])
            if not m:
                out.append(prefix)
                return i
            prefix = prefix + [m.group(0)]
            i += m.end()

    tree(start, [])
    return out


def inline_depths(code):
    """For each `mod name {` block of the file, its (start, end) offsets: a
    `super` inside one names the block's parent, not the file's."""
    spans = []
    for m in re.finditer(r"\bmod\s+" + IDENT + r"\s*\{", code):
        depth, j = 1, m.end()
        while j < len(code) and depth:
            if code[j] == "{":
                depth += 1
            elif code[j] == "}":
                depth -= 1
            j += 1
        spans.append((m.start(), j))
    return spans


def reexports(files, codes):
    """{(module file, name): child file} of every `pub use child::...::name` in a
    module's face (its mod.rs or lib.rs): a path through the face to a name it
    re-exports reaches the child's file, not the face."""
    out = {}
    for key, path in files.items():
        if path.name not in ("mod.rs", "lib.rs"):
            continue
        code = codes[key]
        for m in re.finditer(r"\bpub\s+use\s+", code):
            j = m.end()
            mm = re.match(IDENT, code[j:])
            if not mm or mm.group(0) in ("crate", "super", "self"):
                continue
            first = mm.group(0)
            for p in use_paths(code, j + mm.end()):
                child = file_of(list(key) + [first] + p, files)
                if child is not None and p:
                    out[(key, p[-1])] = child
    return out


def resolve(full, files, faces):
    """The file module a full path reaches (through any face's re-export)."""
    target = file_of(full, files)
    if target is None:
        return None
    rest = full[len(target):]
    if rest and (target, rest[0]) in faces:
        return faces[(target, rest[0])]
    return target


def references(path, code, files, faces):
    """(line, target file module, text) of every path the file names: through
    `crate::`, `super::` and, in a module's face, its own children."""
    me = module_of(path)
    in_bin = (bool(me) and me[0] in BIN_ROOTS) or path.name == "main.rs"
    is_face = path.name in ("mod.rs", "lib.rs")
    spans = inline_depths(code)
    refs = []
    for m in re.finditer(r"\b(crate|super|uh1h_fit)\b(?=\s*::)", code):
        root = m.group(1)
        line = code.count("\n", 0, m.start()) + 1
        if root == "uh1h_fit" and not in_bin:
            continue
        j = m.end()
        base = []
        if root == "super":
            ups = 1
            while True:
                mm = re.match(r"\s*::\s*super\b", code[j:])
                if not mm:
                    break
                ups += 1
                j += mm.end()
            # (the inline modules around it take the first ones)
            ups -= sum(1 for a, b in spans if a < m.start() < b)
            if ups <= 0:
                continue  # the file itself
            base = me[: len(me) - ups]
        for p in use_paths(code, j):
            if root == "uh1h_fit":
                target = file_of(p, files)
                refs.append((line, ("uh1h_fit",) + (target or tuple(p[:1])), "uh1h_fit::" + "::".join(p)))
                continue
            if in_bin:
                continue  # the binary's own modules
            full = base + p if root == "super" else p
            target = resolve(full, files, faces)
            if target is not None:
                refs.append((line, target, f"{root}::" + "::".join(p)))
    if is_face and not in_bin and me:
        # A face's own paths into its children (`record::accept(..)`), not its
        # re-exports and declarations.
        children = {k[len(me)] for k in files if len(k) == len(me) + 1 and k[: len(me)] == tuple(me)}
        for m in re.finditer(r"(?<![:\w])(" + IDENT + r")\s*::", code):
            name = m.group(1)
            if name not in children:
                continue
            before = code[max(0, code.rfind("\n", 0, m.start())) : m.start()]
            if re.search(r"\bpub\s+use\s*$", before) or re.search(r"\bpub\s+use\b", before):
                continue
            # (the inline test module's own paths count as the file's: a test may
            # use any of the module's children)
            if any(a < m.start() < b for a, b in spans):
                continue
            line = code.count("\n", 0, m.start()) + 1
            target = file_of(list(me) + [name], files)
            if target is not None:
                refs.append((line, target, f"{name}::..."))
    return refs


def parse_layers():
    """{top-level module: layer} from the numbered list in src/lib.rs."""
    layers = {}
    for line in (SRC / "lib.rs").read_text().splitlines():
        m = re.match(r"//!\s*(\d+)\.\s+(.*)", line)
        if m:
            for name in re.findall(r"\[`([a-z0-9_]+)`\]", m.group(2)):
                layers[name] = int(m.group(1))
    return layers


def cycles(graph):
    """The strongly connected components with more than one node (Tarjan)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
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
    for v in list(graph):
        if v not in index:
            visit(v)
    return out


def main():
    files = {}
    for p in sorted(SRC.rglob("*.rs")):
        files[tuple(module_of(p))] = p
    layers = parse_layers()
    problems = []
    top = sorted({k[0] for k in files if len(k) >= 1 and k[0] not in BIN_ROOTS})
    for name in top:
        if name not in layers:
            problems.append(f"src/lib.rs: module `{name}` has no layer in the layer comment")
    file_graph = defaultdict(set)
    top_graph = defaultdict(set)
    arrows = defaultdict(int)
    codes = {key: strip_comments_and_strings(path.read_text()) for key, path in files.items()}
    faces = reexports(files, codes)
    for key, path in files.items():
        code = codes[key]
        rel = path.relative_to(ROOT)
        in_bin = (key and key[0] in BIN_ROOTS) or path.name == "main.rs"
        for line, target, text in references(path, code, files, faces):
            if target[0] == "uh1h_fit":
                continue  # the binary may name any of the library
            if in_bin or not key:
                continue
            a, b = key[0], target[0]
            if a != b:
                top_graph[a].add(b)
                arrows[(a, b)] += 1
                la, lb = layers.get(a), layers.get(b)
                if la is not None and lb is not None and lb >= la:
                    what = "the same layer" if lb == la else "a higher layer"
                    problems.append(f"{rel}:{line}: `{a}` (layer {la}) names `{text}` of {what} (`{b}`, layer {lb})")
            elif target != key:
                file_graph[key].add(target)
    for comp in cycles(file_graph):
        names = ", ".join("src/" + "/".join(c) for c in comp)
        problems.append(f"a circle of {len(comp)} files: {names}")
    for comp in cycles(top_graph):
        problems.append(f"a circle of modules: {', '.join(comp)}")
    if "--graph" in sys.argv:
        for (a, b), n in sorted(arrows.items(), key=lambda x: (layers.get(x[0][0], 0), x[0])):
            print(f"{a} ({layers.get(a)}) -> {b} ({layers.get(b)}): {n}")
    n_files = len(files)
    if problems:
        print(f"import layering of src/: {len(problems)} problem(s) in {n_files} files")
        for p in problems:
            print("  " + p)
        return 1
    print(
        f"import layering of src/: {n_files} files, {len(layers)} modules on "
        f"{len(set(layers.values()))} layers, no import from a higher layer, no circle"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
