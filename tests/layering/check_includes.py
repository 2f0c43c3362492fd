#!/usr/bin/python3
"""Layering checks on the includes of include/smarttaxi/ and src/ (run by ctest).

  check_includes.py ROOT cycles   no include cycle among the headers, and none among the modules
  check_includes.py ROOT core     no core header or source includes a tool header or a library the
                                  core must not use (TOML, SQLite, JSON, zlib)

A module is a folder of src/ (agents, env, fare, weather, ..., tool). A header belongs to the
module whose sources implement it: a source implements the header it includes first if it is
named after it (src/weather/fare_weather_toml.cpp implements smarttaxi/fare_weather_toml.hpp,
src/experiment/run_config_core.cpp smarttaxi/run_config.hpp, src/experiment/weather_masks.cpp
smarttaxi/weather_masks.hpp). A header no source implements
belongs to its folder under include/smarttaxi/ (agents/dyna.hpp: agents) or, at the top, to a
module of its own name (metered.hpp: metered). Module A depends on module B if a header
or a source of A includes a header of B. The tool's headers are those of the module "tool" (the
sources in src/tool/); everything else is the core's.
"""
import collections
import os
import re
import sys

INCLUDE = re.compile(r'^\s*#\s*include\s*[<"](smarttaxi/[^">]+)[">]', re.M)
ANY_INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]([^">]+)[">]', re.M)
# What the core must not include: the tool's third-party libraries.
FORBIDDEN_IN_CORE = re.compile(r'^(toml\+\+/|sqlite3\.h$|nlohmann/|zlib\.h$|CLI/)')


def read(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


def files(top, suffixes):
    out = []
    for d, _, names in os.walk(top):
        out += [os.path.join(d, n) for n in names if n.endswith(suffixes)]
    return sorted(out)


def load(root):
    inc = os.path.join(root, "include")
    src = os.path.join(root, "src")
    headers = {}  # "smarttaxi/x.hpp" -> [included smarttaxi headers]
    for p in files(os.path.join(inc, "smarttaxi"), (".hpp", ".h")):
        headers[os.path.relpath(p, inc)] = INCLUDE.findall(read(p))
    sources = {}  # "src/dir/x.cpp" -> (module, [included smarttaxi headers], [all includes], first include)
    for p in files(src, (".cpp",)):
        rel = os.path.relpath(p, root)
        text = read(p)
        all_inc = ANY_INCLUDE.findall(text)
        module = os.path.relpath(p, src).split(os.sep)[0]
        if module.endswith(".cpp"):
            module = "src"
        sources[rel] = (module, INCLUDE.findall(text), all_inc, all_inc[0] if all_inc else None)
    return headers, sources


def header_modules(headers, sources):
    implemented = collections.defaultdict(set)
    for rel, (module, _, _, first) in sources.items():
        if first in headers:
            stem, own = os.path.splitext(os.path.basename(rel))[0], os.path.splitext(os.path.basename(first))[0]
            folder = os.path.basename(os.path.dirname(rel))
            if stem == own or stem.startswith(own + "_") or own == f"{folder}_{stem}":
                implemented[first].add((module, rel))
    module_of, problems = {}, []
    for h in headers:
        mods = {m for m, _ in implemented.get(h, ())}
        if len(mods) > 1:
            problems.append(f"{h} is implemented in more than one module: "
                            + ", ".join(sorted(r for _, r in implemented[h])))
        if mods:
            module_of[h] = sorted(mods)[0]
        else:
            parts = h.split("/")
            module_of[h] = parts[1] if len(parts) > 2 else os.path.splitext(parts[1])[0]
    return module_of, problems


def strongly_connected(graph):
    """Tarjan's algorithm; returns the components with more than one node or a self-loop."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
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
            if len(comp) > 1 or v in graph.get(v, ()):
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def check_cycles(headers, sources):
    errors = []
    for h, incs in headers.items():
        for i in incs:
            if i not in headers:
                errors.append(f"{h} includes {i}, which is not a header of include/smarttaxi/")
    file_graph = {h: {i for i in incs if i in headers} for h, incs in headers.items()}
    for comp in strongly_connected(file_graph):
        errors.append("include cycle among headers: " + " -> ".join(comp)
                      + "\n    " + "\n    ".join(f"{a} includes {b}" for a in comp
                                                 for b in sorted(file_graph[a]) if b in comp))
    module_of, problems = header_modules(headers, sources)
    errors += problems
    edges = collections.defaultdict(set)  # module -> {(module, file, header)}
    for h, incs in headers.items():
        for i in incs:
            if i in module_of and module_of[i] != module_of[h]:
                edges[module_of[h]].add((module_of[i], h, i))
    for rel, (module, incs, _, _) in sources.items():
        for i in incs:
            if i in module_of and module_of[i] != module:
                edges[module].add((module_of[i], rel, i))
    module_graph = {a: {b for b, _, _ in e} for a, e in edges.items()}
    for comp in strongly_connected(module_graph):
        why = [f"{a} -> {b}: {f} includes {i}" for a in comp for b, f, i in sorted(edges[a]) if b in comp]
        errors.append("dependency cycle among modules " + ", ".join(comp) + ":\n    " + "\n    ".join(why))
    return errors


def check_core(headers, sources):
    module_of, problems = header_modules(headers, sources)
    tool = {h for h, m in module_of.items() if m == "tool"}
    errors = list(problems)
    for h, incs in sorted(headers.items()):
        if h in tool:
            continue
        for i in incs:
            if i in tool:
                errors.append(f"core header {h} includes the tool's header {i}")
    for rel, (module, incs, all_inc, _) in sorted(sources.items()):
        if module == "tool":
            continue
        for i in incs:
            if i in tool:
                errors.append(f"core source {rel} includes the tool's header {i}")
        for i in all_inc:
            if FORBIDDEN_IN_CORE.match(i):
                errors.append(f"core source {rel} includes <{i}>, a library the core must not use")
    for h in sorted(headers):
        if h in tool:
            continue
        for i in ANY_INCLUDE.findall(read(os.path.join(ROOT, "include", h))):
            if FORBIDDEN_IN_CORE.match(i):
                errors.append(f"core header {h} includes <{i}>, a library the core must not use")
    if not tool:
        errors.append("no tool header found (src/tool/ moved?): the check would pass vacuously")
    return errors


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[2] not in ("cycles", "core"):
        print("usage: check_includes.py ROOT cycles|core", file=sys.stderr)
        sys.exit(2)
    ROOT = sys.argv[1]
    hdrs, srcs = load(ROOT)
    if not hdrs or not srcs:
        print(f"no headers or sources under {ROOT}", file=sys.stderr)
        sys.exit(2)
    errs = check_cycles(hdrs, srcs) if sys.argv[2] == "cycles" else check_core(hdrs, srcs)
    for e in errs:
        print(e)
    if not errs:
        print(f"ok: {len(hdrs)} headers, {len(srcs)} sources ({sys.argv[2]})")
    sys.exit(1 if errs else 0)
