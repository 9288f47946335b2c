"""Shared fixtures: one GPU context and one renderer for the whole session.

``bpy`` is imported once per process (it is Blender); the GPU context is made by the
project's own ``ensure_gpu`` so the tests exercise the same start-up path as users.
"""

from __future__ import annotations

import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ASSETS = os.path.join(ROOT, "assets")
SHARED_ASSETS = os.path.normpath(os.path.join(ROOT, "..", "shared", "assets"))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)


UNIT = os.path.join(ROOT, "tests", "unit")
"""The pure-numpy tier: runs first (``make test``), with no GPU and without importing ``bpy`` at all."""


@pytest.fixture(scope="session", autouse=True)
def unit_tier_imports_no_blender(request):
    """A session of tests/unit alone ends with ``bpy`` never imported (an error at teardown otherwise)."""
    yield
    items = request.session.items
    if items and all(str(item.path).startswith(UNIT + os.sep) for item in items):
        assert "bpy" not in sys.modules, "a test under tests/unit imported bpy: it belongs in tests/"


def asset(name: str) -> str:
    """Path of a test mesh: the repository's ``assets/`` first, then the workspace's ../shared/assets."""
    path = os.path.join(ASSETS, name)
    if not os.path.exists(path):
        path = os.path.join(SHARED_ASSETS, name)
    return path


@pytest.fixture(scope="session")
def gpu_ready():
    from shadow_addon.core.gpu_context import ensure_gpu

    return ensure_gpu()


@pytest.fixture(scope="session")
def renderer(gpu_ready):
    from shadow_addon.render.renderer import Renderer

    r = Renderer()
    yield r
    r.free()


def load_scene(name: str, **kwargs):
    """The default scene built around one test mesh."""
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.core.scene import scene_from_mesh

    mesh, axes = load_obj(asset(name))
    return scene_from_mesh(mesh, axes, **kwargs)


def recorder(rec: dict):
    """``@check(name)`` for a scripted child session: runs the decorated function at once and records its
    traceback in ``rec["errors"][name]`` instead of stopping, so one failed step leaves the others' results."""
    import traceback

    def check(name):
        def deco(fn):
            try:
                fn()
            except Exception:  # noqa: BLE001 - recorded for the test to show
                rec["errors"][name] = traceback.format_exc()
            return fn

        return deco

    return check


def run_installed_child(script: str, label: str, tmp_path_factory, *args: str):
    """Build the extension zip and run ``python SCRIPT --child ZIP OUT *args`` in a child process with
    its own Blender user folder, as a user's fresh install: ``(process, out folder, record or None)``,
    the record being the JSON the child wrote to ``OUT/record.json``."""
    import json
    import subprocess

    sys.path.insert(0, os.path.join(ROOT, "scripts"))
    try:
        import build_extension
    finally:
        sys.path.pop(0)
    base = tmp_path_factory.mktemp(label)
    zip_path = build_extension.build(str(base / "zip"))
    out = base / "out"
    out.mkdir()
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(base / "user"))
    proc = subprocess.run(
        [sys.executable, os.path.abspath(script), "--child", zip_path, str(out), *args],
        env=env,
        cwd=str(base),
        capture_output=True,
        text=True,
        timeout=600,
    )
    record_path = out / "record.json"
    record = json.loads(record_path.read_text()) if record_path.exists() else None
    return proc, out, record


BLOCK_TRIMESH = r"""
import importlib.abc, runpy, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "trimesh" or name.startswith("trimesh."):
            raise ModuleNotFoundError("No module named 'trimesh' (blocked: a stock Blender has none)")
        return None
sys.meta_path.insert(0, Block())
try:
    import trimesh  # noqa: F401
except ModuleNotFoundError:
    pass
else:
    raise SystemExit("the blocker did not block")
sys.argv = sys.argv[1:]
runpy.run_path(sys.argv[0], run_name="__main__")
"""
"""``python no_trimesh.py SCRIPT ARGS...``: SCRIPT run as in a stock Blender's Python, where ``trimesh`` cannot
be imported (it stops at once if the block does not hold)."""


def render_without_trimesh(tmp_path, *args: str):
    """``scripts/render.py ARGS`` in a child process that cannot import trimesh: the completed process."""
    import subprocess

    wrapper = tmp_path / "no_trimesh.py"
    wrapper.write_text(BLOCK_TRIMESH)
    cmd = [sys.executable, str(wrapper), os.path.join(ROOT, "scripts", "render.py"), *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def no_error(record: dict, name: str) -> None:
    """The child's check ``name`` ran without an exception (its record keeps them under ``errors``)."""
    assert name not in record["errors"], record["errors"].get(name)


def png16(path: str):
    """A PNG as int16 (H, W, 4), row 0 at the top: differences of two images do not wrap around."""
    from shadow_addon.output.files import read_png

    return read_png(path).astype("int16")
