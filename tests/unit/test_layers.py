"""The package's layers import downwards only, and no module imports itself back through others.

Every ``import`` under ``shadow_addon/`` is read with ``ast`` (those inside functions too: a
lazy import is still a dependency) and resolved to a module of the package.  The layers:

    0  core, output         plain data, GPU utilities, files
    1  passes               G-buffer, composite, one module per technique
    2  render, bridge       the renderer and registry; Blender data <-> Scene
    3  reference, cli       oracle, metrics, peers, bench; the command line
    4  sweep, blender       Dask sweeps over the command line; the add-on (properties, operators, panels, ...)

A module may import its own layer or a lower one.  A test of the checker itself makes
sure an upward import and a cycle are caught.
"""

from __future__ import annotations

import ast
import functools
import os

import pytest
from conftest import ROOT

PACKAGE = "shadow_addon"

LAYERS = {
    "core": 0,
    "output": 0,
    "passes": 1,
    "render": 2,
    "bridge": 2,
    "reference": 3,
    "cli": 3,
    "sweep": 4,
    "blender": 4,
}


def modules() -> dict[str, str]:
    """Dotted module name -> file, for every ``.py`` under the package."""
    out = {}
    base = os.path.join(ROOT, PACKAGE)
    for folder, _dirs, files in os.walk(base):
        for f in files:
            if f.endswith(".py"):
                rel = os.path.relpath(os.path.join(folder, f), ROOT)[:-3].replace(os.sep, ".")
                out[rel[: -len(".__init__")] if rel.endswith(".__init__") else rel] = os.path.join(folder, f)
    return out


def imports_of(name: str, path: str, known: set[str]) -> set[str]:
    """The package modules ``name`` imports (``from X import y`` counts ``X.y`` when that is a module)."""
    tree = ast.parse(open(path, encoding="utf-8").read(), path)
    is_pkg = path.endswith("__init__.py")
    package = name if is_pkg else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1])
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module or ""
            targets = [f"{target}.{a.name}" if f"{target}.{a.name}" in known else target for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:  # "shadow_addon.core.mesh.load_obj" -> the module
                t = t.rpartition(".")[0]
            if t and t != name and t != PACKAGE:
                found.add(t)
    return found


def layer_of(module: str) -> int | None:
    parts = module.split(".")
    return LAYERS.get(parts[1]) if len(parts) > 1 else None


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    bad = []
    for mod, deps in graph.items():
        for dep in deps:
            lm, ld = layer_of(mod), layer_of(dep)
            if lm is not None and ld is not None and ld > lm:
                bad.append(f"{mod} (layer {lm}) imports {dep} (layer {ld})")
    return sorted(bad)


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


@functools.cache
def package_graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {name: imports_of(name, path, known) for name, path in mods.items()}


def test_every_module_belongs_to_a_layer():
    unplaced = [m for m in modules() if m != PACKAGE and layer_of(m) is None]
    assert unplaced == []


def test_no_upward_import():
    assert upward_imports(package_graph()) == []


def test_no_import_cycle():
    assert cycles(package_graph()) == []


def test_the_renderer_sits_above_the_passes_it_runs():
    graph = package_graph()
    assert "shadow_addon.passes.shadow_map" in graph["shadow_addon.render.registry"]
    assert {"shadow_addon.passes.composite", "shadow_addon.passes.gbuffer"} <= graph["shadow_addon.render.renderer"]
    assert not any(d.startswith("shadow_addon.blender") for d in graph["shadow_addon.reference.peers"])


def test_the_sidecar_and_specs_live_below_the_entry_points():
    """The sweep's render processes write sidecars and read light specs without the command line."""
    graph = package_graph()
    assert "shadow_addon.cli" not in graph["shadow_addon.sweep.render_server"]
    assert "shadow_addon.output.sidecar" in graph["shadow_addon.sweep.render_server"]
    assert "shadow_addon.output.sidecar" in graph["shadow_addon.cli"]


@pytest.mark.parametrize(
    "graph, upward, cyclic",
    [
        ({"shadow_addon.core.a": {"shadow_addon.passes.b"}, "shadow_addon.passes.b": set()}, 1, 0),
        (
            {
                "shadow_addon.blender.a": {"shadow_addon.blender.b"},
                "shadow_addon.blender.b": {"shadow_addon.blender.a"},
            },
            0,
            1,
        ),
        ({"shadow_addon.blender.a": {"shadow_addon.core.b"}, "shadow_addon.core.b": set()}, 0, 0),
    ],
)
def test_the_checker_catches_what_it_should(graph, upward, cyclic):
    assert len(upward_imports(graph)) == upward
    assert len(cycles(graph)) == cyclic


def test_relative_imports_resolve(tmp_path):
    """``from . import x`` in a package module and ``from ..core.mesh import y`` both resolve to modules."""
    src = tmp_path / "m.py"
    src.write_text("from . import state\nfrom ..core.mesh import load_obj\nfrom .. import passes\n")
    known = {"shadow_addon.blender.state", "shadow_addon.core.mesh", "shadow_addon.passes", "shadow_addon.blender.m"}
    got = imports_of("shadow_addon.blender.m", str(src), known)
    assert got == {"shadow_addon.blender.state", "shadow_addon.core.mesh", "shadow_addon.passes"}
