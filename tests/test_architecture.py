"""The layers of the code (docs/architecture.md), read from the source with ast.

From the bottom: dem (the DEM engine) and fluid_ref (the resolved reference fluid) know
nothing of hybrid; hybrid.errors (the user errors) imports nothing of hybrid;
hybrid.forces (the force laws) stands on dem only; hybrid.core (one scene, one run) on the
forces; hybrid.post (a run's results shown) on core; hybrid.studies (many runs) on core and
post; hybrid.cli (the commands) on everything.  No two modules import each other, directly
or round a circle, counting the imports inside functions; an import inside a function is
there only for start-up time (it loads a library that is slow to import and that only some
commands need, or, in hybrid.cli, a command's own studies or outputs) and says so in a comment
on its line.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("dem", "fluid_ref", "hybrid")

#: module (or package prefix) -> what it must not import (packages and their modules)
FORBIDDEN = {
    "dem": ("hybrid", "fluid_ref"),
    "fluid_ref": ("hybrid",),
    "hybrid.errors": ("hybrid",),
    "hybrid.forces": ("hybrid.core", "hybrid.studies", "hybrid.post", "hybrid.cli"),
    "hybrid.core": ("hybrid.studies", "hybrid.post", "hybrid.cli"),
    "hybrid.post": ("hybrid.studies", "hybrid.cli"),
    "hybrid.studies": ("hybrid.cli",),
}
#: libraries slow to import that only some commands need (seconds on the 2-core test
#: machine, python -X importtime: matplotlib.pyplot 1.6, pyvista 1.4, distributed 1.1,
#: py-pde 0.5): the reasons an import may wait inside a function
SLOW = ("matplotlib", "pyvista", "meshio", "dask", "distributed", "pde", "fluid_ref", "fmm3dpy")


#: the wings whose modules the command line loads only in the command that needs them: the
#: studies and the outputs (~0.4 s of hybrid's own import time, which `hybrid run` and
#: `--help` do not pay); core, which a run needs, is imported at the top
COMMAND_WINGS = ("hybrid.studies", "hybrid.post")


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def sources(root: Path = ROOT) -> dict[str, Path]:
    """Every module of PACKAGES under ``root``, by dotted name."""
    return {module_name(p, root): p for package in PACKAGES
            for p in sorted((root / package).rglob("*.py")) if "__pycache__" not in p.parts}


def imports(name: str, path: Path, known) -> list[tuple[str, int, bool, str]]:
    """(imported module, line, inside a function, source line) of each import in the module:
    a `from package import module` names the module; relative imports resolved."""
    text = path.read_text()
    lines = text.splitlines()
    tree = ast.parse(text)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    nested = {id(node) for f in ast.walk(tree)
              if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
              for node in ast.walk(f)}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            targets = [f"{module}.{a.name}" for a in node.names
                       if f"{module}.{a.name}" in known] or [module]
        else:
            continue
        for target in targets:
            out.append((target, node.lineno, id(node) in nested, lines[node.lineno - 1]))
    return out


def within(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def graph(root: Path = ROOT) -> dict[str, dict[str, tuple[int, bool, str]]]:
    """module -> {module of PACKAGES it imports: (line, inside a function, source line)}."""
    known = sources(root)
    out = {}
    for name, path in known.items():
        edges = {}
        for target, line, nested, src in imports(name, path, known):
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name and not within(name, target):
                edges.setdefault(target, (line, nested, src))
        out[name] = edges
    return out


def layer_violations(root: Path = ROOT) -> list[str]:
    bad = []
    for name, edges in graph(root).items():
        for prefix, banned in FORBIDDEN.items():
            if not within(name, prefix):
                continue
            for target, (line, _, src) in edges.items():
                if any(within(target, b) for b in banned) and not within(target, prefix):
                    bad.append(f"{name}:{line} imports {target} ({prefix} must not import "
                               f"{', '.join(banned)}): {src.strip()}")
    return bad


def cycles(root: Path = ROOT) -> list[list[str]]:
    """The import circles (strongly connected sets of two or more modules), each sorted."""
    g = {n: sorted(e) for n, e in graph(root).items()}
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):                         # Tarjan (1972); the graph has ~150 modules
        index[v] = low[v] = len(index)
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
                found.append(sorted(comp))
    for v in sorted(g):
        if v not in index:
            visit(v)
    return found


def slow_libraries(root: Path = ROOT) -> dict[str, set[str]]:
    """module of PACKAGES -> the SLOW libraries its import loads (its module-level imports,
    transitively)."""
    known = sources(root)
    top = {name: [t for t, _, nested, _ in imports(name, path, known) if not nested]
           for name, path in known.items()}
    loads = {n: {s for t in ts for s in SLOW if within(t, s)} | {s for s in SLOW if within(n, s)}
             for n, ts in top.items()}
    grew = True
    while grew:                               # to the fixed point: the graph has no circle
        grew = False
        for n, ts in top.items():
            more = set().union(*(loads.get(t, set()) for t in ts)) - loads[n]
            if more:
                loads[n] |= more
                grew = True
    return loads


def late_import_faults(root: Path = ROOT) -> list[str]:
    """Imports inside functions that start-up time does not need (they load no SLOW library
    that the module's own imports do not load already: they belong at the top) or that do
    not say why (no comment on the line)."""
    known = sources(root)
    loads = slow_libraries(root)
    bad = []
    for name, path in known.items():
        for target, line, nested, src in imports(name, path, known):
            if not nested:
                continue
            owner = target
            while owner and owner not in known:
                owner = owner.rpartition(".")[0]
            adds = ({s for s in SLOW if within(target, s)} | loads.get(owner, set())) - loads[name]
            if name == "hybrid.cli" and any(within(owner, w) for w in COMMAND_WINGS):
                adds = adds or {"the command's own modules"}
            if not adds:
                bad.append(f"{name}:{line}: {target} loads no slow library that {name} does not "
                           f"load already: import it at the top ({src.strip()})")
            elif "#" not in src:
                bad.append(f"{name}:{line}: {target} loads {', '.join(sorted(adds))}: say so in "
                           f"a comment on the line ({src.strip()})")
    return bad


def test_each_layer_imports_only_those_below():
    assert layer_violations() == []


def test_no_import_circles():
    assert cycles() == []


def test_imports_inside_functions_are_for_start_up_time_and_say_so():
    assert late_import_faults() == []


def test_the_checks_catch_a_planted_violation(tmp_path):
    """Each check fails on a tree with one bad import planted (a copy of three modules)."""
    for package, text in (("dem", "import numpy\n"),
                          ("hybrid", ""), ("hybrid/core", "from hybrid import errors\n"),
                          ("hybrid/studies", "from hybrid.core import case\n")):
        (tmp_path / package).mkdir(parents=True, exist_ok=True)
        (tmp_path / package / "__init__.py").write_text("")
    (tmp_path / "fluid_ref").mkdir()
    (tmp_path / "fluid_ref" / "__init__.py").write_text("")
    (tmp_path / "hybrid" / "errors.py").write_text("")
    (tmp_path / "hybrid" / "core" / "case.py").write_text("from hybrid import errors\n")
    (tmp_path / "hybrid" / "studies" / "sweep.py").write_text("from hybrid.core import case\n")
    assert layer_violations(tmp_path) == [] and cycles(tmp_path) == []
    assert late_import_faults(tmp_path) == []
    (tmp_path / "hybrid" / "core" / "case.py").write_text(
        "from hybrid import errors\nfrom hybrid.studies import sweep\n")
    assert [v.split(" (")[0] for v in layer_violations(tmp_path)] == [
        "hybrid.core.case:2 imports hybrid.studies.sweep"]
    assert cycles(tmp_path) == [["hybrid.core.case", "hybrid.studies.sweep"]]
    (tmp_path / "dem" / "__init__.py").write_text("def f():\n    from hybrid import errors\n"
                                                  "    import matplotlib\n")
    assert any(v.startswith("dem:2 imports hybrid.errors") for v in layer_violations(tmp_path))
    faults = late_import_faults(tmp_path)
    assert [f.split(":")[:2] + [f.split(": ")[1].split(" ")[0]] for f in faults] == [
        ["dem", "2", "hybrid.errors"], ["dem", "3", "matplotlib"]]
    assert "import it at the top" in faults[0] and "say so in a comment" in faults[1]


@pytest.mark.parametrize("package", PACKAGES)
def test_every_module_is_seen(package):
    """The checks read every module (a package the walk missed would pass unread)."""
    names = sources()
    assert sum(within(n, package) for n in names) >= 5
