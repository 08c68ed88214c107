"""The Python examples of README.md and docs/library.md run as written.

README's library example also says what it shows: it prints what it computed, uses every name
it imports, and shows the losses and the guided optimizer that its text promises.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


def _unused_imports(code: str) -> list[str]:
    """The names an example imports but never uses."""
    tree = ast.parse(code)
    imported = {(a.asname or a.name).split(".")[0] for node in ast.walk(tree)
                if isinstance(node, (ast.Import, ast.ImportFrom)) for a in node.names}
    used = {node.id for node in ast.walk(tree) if isinstance(node, ast.Name)}
    return sorted(imported - used)


@pytest.mark.parametrize("doc", ["README.md", "docs/library.md"])
def test_python_examples_run(doc, capsys):
    blocks = _blocks(ROOT / doc)
    assert blocks, f"{doc} has no python example"
    for code in blocks:
        exec(compile(code, doc, "exec"), {"__name__": "__doc_example__"})
        assert not _unused_imports(code), f"{doc}: imported, never used: {_unused_imports(code)}"
    if doc == "README.md":
        out = capsys.readouterr().out
        tle = re.search(r"after 1000 steps: time-loop error (\S+), \|C\| = (\S+)", out)
        assert tle and float(tle.group(2)) > 0, out
        e_g = re.search(r"motor teaching error over 50 guided steps: (\S+) -> (\S+)", out)
        assert e_g and float(e_g.group(2)) < float(e_g.group(1)), out  # guidance pulls K to y_G
        code = blocks[0]
        for shown in ("time_loop_error(", "motor_teaching_error(", "GuidedHomeokinesis(",
                      "opt.step(guidance_grads="):
            assert shown in code, shown


def test_unused_imports_are_found():
    assert _unused_imports("import torch\nfrom a import b, c as d\nprint(b)") == ["d", "torch"]
