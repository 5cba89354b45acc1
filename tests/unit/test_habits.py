"""House habits that a reviewer would otherwise have to remember.

- ``mypy --strict`` on all of ``swarm/`` (pyproject's ``[tool.mypy]``: strict, and
  the untyped calls into mcap and zenoh excused), and no ``type: ignore`` without
  its reason on its line;
- every public function, method and class of the pure layers (``swarm/model``,
  ``swarm/bus``) and of the RL environment (``swarm/env``, a public surface) has a
  docstring (the house rule: with its units).
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
STRICT = ["swarm/model", "swarm/bus", "swarm/env"]


@pytest.mark.integration
def test_swarm_is_mypy_strict_clean():
    out = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental",
                          "swarm"], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr


#: ``# type: ignore[code]`` and what follows it on the line.
IGNORE = re.compile(r"#\s*type:\s*ignore(\[[^\]]*\])?(?P<rest>.*)$")


def unexplained_ignores(text: str) -> list[int]:
    """The lines of ``text`` whose ``type: ignore`` gives no reason after it (a
    ``# comment`` on the same line)."""
    return [n for n, line in enumerate(text.splitlines(), 1)
            if (m := IGNORE.search(line)) and not re.match(r"\s*(#|-|—|:)\s*\S",
                                                             m.group("rest"))]


def test_every_type_ignore_says_why():
    found = {str(p.relative_to(ROOT)): lines for p in sorted((ROOT / "swarm").rglob("*.py"))
             if (lines := unexplained_ignores(p.read_text(encoding="utf-8")))}
    assert not found, f"type: ignore without a reason: {found}"


def test_the_ignore_check_sees_one_without_a_reason():
    assert unexplained_ignores("x = f()  # type: ignore[arg-type]\n"
                               "y = g()  # type: ignore[misc]  # g is untyped\n") == [1]


def public_definitions(path: Path) -> list[tuple[str, ast.AST]]:
    """(qualified name, node) of every public class, function and method of a module."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: list[tuple[str, ast.AST]] = []

    def visit(body: list[ast.stmt], prefix: str) -> None:
        for node in body:
            if isinstance(node, ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef) \
                    and not node.name.startswith("_"):
                found.append((prefix + node.name, node))
                if isinstance(node, ast.ClassDef):
                    visit(node.body, f"{prefix}{node.name}.")

    visit(tree.body, "")
    return found


FILES = sorted(p for d in STRICT for p in (ROOT / d).glob("*.py"))


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(ROOT)) for p in FILES])
def test_public_definitions_have_docstrings(path):
    missing = [name for name, node in public_definitions(path)
               if ast.get_docstring(node) is None]  # type: ignore[arg-type]
    assert not missing, f"{path.relative_to(ROOT)}: no docstring: {', '.join(missing)}"


def test_the_docstring_check_sees_a_missing_one(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("class A:\n    def f(self):\n        return 1\n")
    assert [n for n, _ in public_definitions(bad)] == ["A", "A.f"]
