"""The project's import graph: no cycles, and the layers import downwards only.

Every module of ``hmm_core``, ``engines`` and ``validation`` is parsed (not
imported) and every ``import`` statement in it, at module level or inside a
function, becomes an edge to the project module it names (``from pkg import
name`` names the submodule ``pkg.name`` when there is one, else ``pkg``
itself). The graph must have no cycle, ``hmm_core`` must not import
``engines`` or ``validation``, and the compiled-kernel leaves must import
nothing of the package but the layout and each other.
"""
from __future__ import annotations

import ast
from pathlib import Path

from conftest import ROOT

PACKAGES = ("hmm_core", "engines", "validation")
#: leaves: modules that may import only these project modules
LEAVES = {"hmm_core.compiled.layout": set(), "hmm_core.problem.errors": set(), "hmm_core.problem.checks": set(),
          "hmm_core.compiled.linalg": set(), "hmm_core.compiled.kernels": {"hmm_core.compiled.layout"},
          "hmm_core.compiled.batchkernel": {"hmm_core.compiled.layout", "hmm_core.compiled.kernels", "hmm_core.compiled.linalg"}}


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in (ROOT / pkg).rglob("*.py"):
            rel = p.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = p
    return out


def imports_of(name: str, path: Path, known: set) -> set:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_pkg = path.name == "__init__.py"
    here = name if is_pkg else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                for i in range(len(parts), 0, -1):
                    cand = ".".join(parts[:i])
                    if cand in known:
                        found.add(cand)
                        break
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")
                if node.level > 1:
                    base = base[:-(node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for a in node.names:
                sub = f"{mod}.{a.name}"
                if sub in known:
                    found.add(sub)
                elif mod in known:
                    found.add(mod)
    found.discard(name)
    return found


def graph() -> dict[str, set]:
    mods = modules()
    known = set(mods)
    return {m: imports_of(m, p, known) for m, p in mods.items()}


def cycles(g: dict[str, set]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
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

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def test_the_graph_is_real():
    """The parser sees the project's imports (a test that cannot fail would see none)."""
    g = graph()
    assert "hmm_core.compiled.batchkernel" in g["hmm_core.loads.common"]
    assert "hmm_core.compiled.batchkernel" in g["engines.hmm"]
    assert "hmm_core.compiled.layout" in g["hmm_core.compiled.kernels"]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycles():
    assert cycles(graph()) == []


def test_hmm_core_imports_neither_engines_nor_validation():
    bad = {m: sorted(d for d in deps if not d.startswith("hmm_core"))
           for m, deps in graph().items() if m.startswith("hmm_core")}
    assert {m: d for m, d in bad.items() if d} == {}


def test_kernel_leaves_import_only_the_layout():
    g = graph()
    for leaf, allowed in LEAVES.items():
        assert g[leaf] <= allowed, (leaf, g[leaf] - allowed)


def test_import_validation_stays_light():
    """``import validation`` (every CLI's --help and listings) loads neither pandas nor the
    report; ``validation.load_results`` and ``validation.testing`` load on first use."""
    import subprocess
    import sys

    code = ("import sys, validation; heavy = ('pandas', 'validation.reporting.report', 'validation.output.results',"
            " 'validation.testing'); print([m for m in heavy if m in sys.modules]); "
            "validation.load_results, validation.testing.assert_engines_agree; "
            "print(sorted(m for m in heavy if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"PYTHONPATH": str(ROOT), "PATH": ""}, check=True).stdout.split("\n")
    assert out[0] == "[]"
    assert out[1] == "['validation.output.results', 'validation.testing']"
