"""Every third-party import is declared in pyproject.toml, as a range; constraints.txt pins it.

The imports are read from the source (every ``import``/``from`` statement, inside functions
too) of gso_torch, sims, benchmarks and tests; a module maps to the distributions that
installed it (``importlib.metadata.packages_distributions``).
"""

from __future__ import annotations

import ast
import re
import sys
from importlib.metadata import packages_distributions
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

if sys.version_info >= (3, 11):
    import tomllib
else:  # declared in the test extra for Python 3.10
    import tomli as tomllib

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("gso_torch", "sims", "benchmarks", "tests")
#: Top-level names that are this repository's own (the packages, the test helpers).
OWN = {*PACKAGES, "conftest"}
#: Hydra's plugin namespace: its modules come from the launcher packages, declared as such.
NAMESPACES = {"hydra_plugins"}


def requirements(here_only: bool = False) -> dict[str, Requirement]:
    """pyproject.toml's requirements (runtime and every extra), by canonical name; ``here_only``:
    only those whose environment marker holds for this Python."""
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    reqs = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        reqs += extra
    return {canonicalize_name(r.name): r for r in map(Requirement, reqs)
            if not here_only or r.marker is None or r.marker.evaluate({"extra": ""})}


def imported_modules() -> dict[str, set[str]]:
    """Top-level module name -> the files that import it (absolute imports only)."""
    found: dict[str, set[str]] = {}
    for pkg in PACKAGES:
        for path in (REPO / pkg).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                names = []
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                for name in names:
                    found.setdefault(name.split(".")[0], set()).add(str(path.relative_to(REPO)))
    return found


def constraints() -> dict[str, str]:
    """constraints.txt's pins, canonical name -> version."""
    pins = {}
    for line in (REPO / "constraints.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, version = line.split("==")
            pins[canonicalize_name(name)] = version
    return pins


def test_every_third_party_import_is_declared() -> None:
    declared = requirements()
    dists = packages_distributions()
    missing = []
    for module, files in sorted(imported_modules().items()):
        if module in sys.stdlib_module_names or module in OWN or module in NAMESPACES:
            continue
        if module.startswith(("test_", "_")) and (REPO / "tests" / f"{module}.py").exists():
            continue  # a test module or helper (tests/_x.py) importing another (tests/ is on sys.path)
        names = {canonicalize_name(d) for d in dists.get(module, [module])}
        if not names & declared.keys():
            missing.append(f"{module} ({', '.join(sorted(names))}; imported in {', '.join(sorted(files)[:3])})")
    assert not missing, "imported but not declared in pyproject.toml: " + "; ".join(missing)


def test_requirements_are_ranges_and_constraints_pin_each_within_them() -> None:
    pins = constraints()
    for req in requirements().values():
        assert req.specifier, f"{req} has no range"
        assert not any(s.operator in ("==", "===") for s in req.specifier), f"{req} is a pin, not a range"
    for name, req in requirements(here_only=True).items():
        if name in ("hydra-submitit-launcher", "imageio-ffmpeg"):
            continue  # extras make install does not install (slurm, video)
        assert name in pins, f"{req.name} is not pinned in constraints.txt"
        assert req.specifier.contains(pins[name], prereleases=True), \
            f"constraints.txt pins {req.name}=={pins[name]}, outside pyproject.toml's {req.specifier}"


def test_make_install_uses_the_constraints_for_every_install() -> None:
    recipe = (REPO / "Makefile").read_text().split("$(STAMP):", 1)[1].split("\n\n", 1)[0]
    installs = [ln for ln in recipe.splitlines() if "pip install" in ln]
    assert len(installs) == 2 and installs[0].rstrip().endswith(" torch")  # torch first
    for ln in installs:
        assert "-c constraints.txt" in ln, ln
        assert not re.search(r"==\d", ln), f"a version in the Makefile, not in constraints.txt: {ln}"
