#!/usr/bin/env python3
"""The library's module graph from its `crate::` paths, and the check that it has no cycle.

Every `crate::<module>` named in a file of `src/<module>/` or `src/<module>.rs` (the binary,
`src/main.rs` and `src/cmd/`, is left out: it sits on top) is an edge between top-level
modules. Prints the edges with the files that make them; exits 1 if the graph has a cycle
or an edge runs up the layer order below, 0 otherwise. `--graph` prints every edge.
"""
import pathlib
import re
import sys

# The layer order, lowest first: a module may name only modules before it. Modules not
# listed are checked for cycles only.
LAYERS = [
    "files", "stats", "mujoco_log", "progress", "pypi", "ycb", "pybullet_objects",
    "hand", "dexgraspbench_geometry", "dummy_arm", "object", "partial", "energy",
    "run::record", "optimize", "scene", "validate", "estimate", "run_config", "run",
    "diffusion", "tables", "report", "export", "shard", "experiment", "bench",
]
# Modules that are one layer of their own though they sit in another's folder:
# `run::record`, the grasp record, lies below the optimiser that writes it, the rest of
# `run` above the validator and the sampler whose settings and outcomes it holds.
SUBLAYERS = {"run": ["record"]}
# The re-exports of `crate::partial` at the crate's root.
ALIASES = {"gpis": "partial", "observe": "partial"}
# Edges that are known and printed but not failed (none: add one only with its reason).
KNOWN = set()

SRC = pathlib.Path(__file__).resolve().parent.parent / "src"
PATH = re.compile(r"\bcrate::(\w+)(?:::(\w+))?")
GROUP = re.compile(r"\bcrate::\{([^}]*)\}", re.S)


def node(top, sub):
    top = ALIASES.get(top, top)
    return f"{top}::{sub}" if sub in SUBLAYERS.get(top, ()) else top


def module_of(path):
    rel = path.relative_to(SRC)
    if rel.parts[0] in ("main.rs", "cmd", "lib.rs"):
        return None
    if len(rel.parts) == 1:
        return rel.parts[0][:-3]
    sub = rel.parts[1][:-3] if rel.parts[1].endswith(".rs") else rel.parts[1]
    return node(rel.parts[0], sub)


def strip_comments(text):
    return "\n".join(line.split("//", 1)[0] for line in text.splitlines())


def edges():
    found = {}
    for path in sorted(SRC.rglob("*.rs")):
        src = module_of(path)
        if src is None:
            continue
        text = strip_comments(path.read_text())
        names = {node(top, sub) for top, sub in PATH.findall(text)}
        for group in GROUP.findall(text):
            for name in group.split(","):
                parts = [p.strip() for p in name.split("::")] + [""]
                if parts[0]:
                    names.add(node(parts[0], parts[1]))
        for dst in names:
            if dst != src and dst not in ("V3", "self") and dst[0].islower():
                found.setdefault((src, dst), set()).add(str(path.relative_to(SRC.parent)))
    return found


def cycles(found):
    graph = {}
    for src, dst in found:
        graph.setdefault(src, set()).add(dst)
    out, state = [], {}

    def visit(node, stack):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                out.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])
    return out


def main():
    found = edges()
    if "--graph" in sys.argv:
        for (src, dst), files in sorted(found.items()):
            print(f"{src} -> {dst}  ({', '.join(sorted(files))})")
    bad = 0
    for edge in sorted(KNOWN & found.keys()):
        print(f"known: {edge[0]} -> {edge[1]}  ({', '.join(sorted(found[edge]))})")
    for cycle in cycles({e: f for e, f in found.items() if e not in KNOWN}):
        print("cycle: " + " -> ".join(cycle))
        bad += 1
    rank = {m: i for i, m in enumerate(LAYERS)}
    for (src, dst), files in sorted(found.items()):
        if (src, dst) not in KNOWN and src in rank and dst in rank and rank[dst] > rank[src]:
            print(f"upward: {src} -> {dst}  ({', '.join(sorted(files))})")
            bad += 1
    print(f"module graph: {len(found)} edges, {bad} problems")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
