"""Size limits of the package (issue 21): no module in ``shadow_addon/`` over 600 lines, no function over 80.

Long modules and functions are where layers blur and closures pile up; the limits keep each piece readable in
one sitting.  Read with ``ast`` (no import), so it runs in the unit tier.
"""

from __future__ import annotations

import ast
import os

from conftest import ROOT

MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80

NOT_YET_SPLIT: tuple[str, ...] = ()
"""TEMPORARY exemptions while a module is being split on another branch; empty since the two shadow techniques
became packages (issue 21 item 1).  Nothing is to be added here."""


def _sources():
    for folder, _dirs, files in os.walk(os.path.join(ROOT, "shadow_addon")):
        for name in sorted(files):
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                rel = os.path.relpath(path, ROOT).replace(os.sep, "/")
                if not (NOT_YET_SPLIT and rel.startswith(NOT_YET_SPLIT)):
                    yield rel, path


def _too_long():
    modules, functions = [], []
    for rel, path in _sources():
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
        lines = len(text.splitlines())
        if lines > MAX_MODULE_LINES:
            modules.append(f"{rel}: {lines} lines")
        for node in ast.walk(ast.parse(text, rel)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    functions.append(f"{rel}:{node.lineno} {node.name}: {length} lines")
    return modules, functions


def test_no_module_over_600_lines():
    assert _too_long()[0] == []


def test_no_function_over_80_lines():
    assert _too_long()[1] == []


def test_the_scan_sees_the_package():
    """The scan reads every module (but the temporary exceptions): a wrong root would pass vacuously."""
    found = dict(_sources())
    assert "shadow_addon/cli.py" in found and "shadow_addon/passes/ssao.py" in found and len(found) > 50
    assert not any(NOT_YET_SPLIT and rel.startswith(NOT_YET_SPLIT) for rel in found)
