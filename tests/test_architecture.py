"""The structure of the packages (docs/architecture.md): no import circle, and the layers.

The imports are read from the source (``ast``): every ``import`` and ``from ... import`` of every
module of ``gso_torch`` and ``sims``, at the top of a module and inside its functions alike (an
import moved into a function to dodge a circle is still a circle). ``from pkg import name``
counts as an import of ``pkg.name`` where that is a module, else of ``pkg``. Importing a
submodule also runs its package's ``__init__``; that implicit step is not an edge (a package
that re-exports its modules would otherwise always be a circle).
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("gso_torch", "sims")
#: What the library layer never imports (docs/architecture.md: gso_torch is torch only).
FORBIDDEN_IN_GSO_TORCH = ("sims", "hydra", "omegaconf", "pybullet", "pybullet_utils", "mujoco")
#: Which of our modules each group may import (prefixes), bottom to top (docs/architecture.md):
#: gso_torch below everything; the robots, the measures and the run picture below the runner, the
#: report and the renderer; none of those three imports another; sims.clips and sims.gym_env on
#: top. A package's modules may import each other.
MAY_IMPORT = {
    "gso_torch": ("gso_torch",),
    "sims._stdio": ("sims._stdio",),
    "sims.metrics": ("sims.metrics",),
    "sims.robots": ("gso_torch", "sims.robots", "sims._stdio"),
    "sims.plots": ("sims.metrics", "sims.plots"),
    "sims.render": ("sims.robots", "sims.render"),
    "sims.runner": ("gso_torch", "sims._stdio", "sims.metrics", "sims.robots", "sims.plots",
                    "sims.runner"),
    "sims.report": ("sims.report", "sims.metrics", "sims.plots", "sims.robots"),
    # the live page (a run callback, on top of the runner: gso-run loads it by name, live=true)
    "sims.live": ("sims.live", "sims.runner", "sims.robots", "sims.metrics"),
}


def modules(root: Path = REPO, packages: tuple[str, ...] = PACKAGES) -> dict[str, Path]:
    """Every module of ``packages`` under ``root``: dotted name -> file."""
    out = {}
    for pkg in packages:
        for f in sorted((root / pkg).rglob("*.py")):
            parts = list(f.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = f
    return out


def imports(name: str, path: Path, known: set[str],
            packages: tuple[str, ...] = PACKAGES) -> tuple[set[str], set[str]]:
    """The modules of ``known`` that module ``name`` (file ``path``) imports anywhere in it, and
    the top-level names of the other (external) packages it imports."""
    is_pkg = path.name == "__init__.py"
    ours: set[str] = set()
    external: set[str] = set()

    def add(target: str) -> None:
        while target and target not in known:  # a name inside a module: the module
            target = target.rpartition(".")[0]
        if target:
            ours.add(target)

    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                top = alias.name.split(".")[0]
                if top in packages:
                    add(alias.name)
                else:
                    external.add(top)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                if not is_pkg:
                    base.pop()
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] not in packages:
                external.add(target.split(".")[0])
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                add(sub if sub in known else target)
    ours.discard(name)
    return ours, external


def graph(root: Path = REPO, packages: tuple[str, ...] = PACKAGES
          ) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """``(edges, external)``: our modules each module imports, and its external packages."""
    mods = modules(root, packages)
    edges, external = {}, {}
    for name, path in mods.items():
        edges[name], external[name] = imports(name, path, set(mods), packages)
    return edges, external


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """One circle ``[a, b, ..., a]`` through each strongly connected group of modules (Tarjan),
    then the group's other modules."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.add(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(group)

    for v in sorted(edges):
        if v not in index:
            visit(v)
    out = []
    for group in groups:  # a shortest circle back to the group's first module, by BFS
        start = min(group)
        prev: dict[str, str] = {}
        frontier = [start]
        while frontier and start not in prev:
            nxt = []
            for v in frontier:
                for w in sorted(edges[v] & group):
                    if w not in prev:
                        prev[w] = v
                        nxt.append(w)
            frontier = nxt
        path = [start]
        while len(path) == 1 or path[-1] != start:
            path.append(prev[path[-1]])
        out.append(path[::-1] + sorted(group - set(path)))
    return out


def test_the_check_sees_a_circle_through_a_function(tmp_path: Path) -> None:
    """A circle made of a function-level, a relative and a ``from pkg import module`` import is
    found (the check would be blind otherwise); the package's own ``__init__`` is no edge."""
    pkg = tmp_path / "pkgx"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from .a import f\n")
    (pkg / "a.py").write_text("import os\n\ndef f():\n    from .sub import b\n    return b\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "b.py").write_text("from pkgx import a\nfrom .. import a as again\n")
    edges, external = graph(tmp_path, ("pkgx",))
    assert edges["pkgx.a"] == {"pkgx.sub.b"} and external["pkgx.a"] == {"os"}
    assert edges["pkgx.sub.b"] == {"pkgx.a"}
    assert cycles(edges) == [["pkgx.a", "pkgx.sub.b", "pkgx.a"]]
    assert cycles({"a": {"b"}, "b": {"c", "d"}, "c": {"a"}, "d": {"b"}}) == [
        ["a", "b", "c", "a", "d"]]


def test_no_import_circle() -> None:
    found = cycles(graph()[0])
    assert not found, "import circles (a circle, then its group's other modules): " + "; ".join(
        " -> ".join(c) for c in found)


def test_gso_torch_imports_torch_only() -> None:
    """The library never imports the simulation, Hydra, OmegaConf or an engine."""
    edges, external = graph()
    bad = {
        name: sorted(x for x in external[name] | {e.split(".")[0] for e in edges[name]}
                     if x in FORBIDDEN_IN_GSO_TORCH)
        for name in edges if name.split(".")[0] == "gso_torch"
    }
    bad = {k: v for k, v in bad.items() if v}
    assert not bad, f"gso_torch imports what it must not: {bad}"


def test_layers() -> None:
    """Each group imports only the groups below it (:data:`MAY_IMPORT`)."""
    edges, _ = graph()
    wrong = []
    for name, targets in sorted(edges.items()):
        group = max((g for g in MAY_IMPORT if name == g or name.startswith(g + ".")),
                    key=len, default=None)
        if group is None:
            continue
        for t in sorted(targets):
            if not any(t == a or t.startswith(a + ".") for a in MAY_IMPORT[group]):
                wrong.append(f"{name} -> {t}")
    assert not wrong, "imports against the layers: " + ", ".join(wrong)


OPTIONAL = {"sims.robots.engines.mujoco": "mujoco"}


@pytest.mark.parametrize("name", sorted(m for m in modules() if not m.endswith(".__main__")))
def test_every_module_imports(name: str) -> None:
    """Each module imports (``__main__`` modules are scripts: importing one runs it)."""
    need = OPTIONAL.get(name)
    if need is not None and importlib.util.find_spec(need) is None:
        pytest.skip(f"{need} is not installed")
    importlib.import_module(name)
