"""Code size: no function over 80 lines and no class over 300 lines in the packages.

A definition's size is its lines from the ``def`` / ``class`` line to the last line of its
body (decorators excluded; docstring, comments and nested definitions included); nested
functions and classes are also measured on their own. The test reports the largest
function and class either way (``pytest -rP`` shows it on success).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

from tests.paths import ROOT

PACKAGES = ("fmus", "master", "synthesis")
LIMITS = {"function": 80, "class": 300}

@dataclass(frozen=True)
class Definition:
    """A function or class: where (``path:Outer.name``), what, how many lines."""

    where: str
    kind: str
    lines: int

    @property
    def over(self) -> bool:
        return self.lines > LIMITS[self.kind]


def definitions_in(source: str, path: str) -> list[Definition]:
    """Every function and class defined in ``source``, nested ones included."""
    found: list[Definition] = []

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = prefix + child.name
                kind = "class" if isinstance(child, ast.ClassDef) else "function"
                found.append(Definition(f"{path}:{name}", kind,
                                        child.end_lineno - child.lineno + 1))
                walk(child, name + ".")
            else:
                walk(child, prefix)

    walk(ast.parse(source), "")
    return found


def definitions(root: Path = ROOT) -> list[Definition]:
    """Every definition in the packages' modules."""
    out = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            out += definitions_in(path.read_text(), path.relative_to(root).as_posix())
    return out


def _largest(defs: list[Definition]) -> str:
    return "; ".join(
        f"largest {kind}: {d.where} ({d.lines} lines)"
        for kind in LIMITS
        for d in [max((d for d in defs if d.kind == kind), key=lambda d: d.lines)])


def test_no_function_over_80_lines_and_no_class_over_300() -> None:
    defs = definitions()
    over = sorted((d for d in defs if d.over), key=lambda d: -d.lines)
    report = _largest(defs)
    print(report)
    assert not over, (f"over the limits ({LIMITS}): "
                      + ", ".join(f"{d.where} ({d.lines})" for d in over) + f"; {report}")


def test_sizes_count_from_the_definition_to_its_last_line() -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(79))
    source = (f"@decorator\ndef small():\n{body}\n\n"
              f"def big():\n{body}\n    x = 0\n\n"
              f"class C:\n    def m(self):\n        pass\n" + "    y = 1\n" * 297)
    sizes = {d.where: (d.lines, d.over) for d in definitions_in(source, "m.py")}
    assert sizes == {"m.py:small": (80, False), "m.py:big": (81, True),
                     "m.py:C": (300, False), "m.py:C.m": (2, False)}
    assert definitions_in(source + "    z = 2\n", "m.py")[2].over  # 301 lines
