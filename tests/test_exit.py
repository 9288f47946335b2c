"""A script that renders with the engine and just ends must exit 0, with no GPU object left behind.

How the ``bpy`` module (5.0.1) shuts down, as measured with gdb on this machine: first the
``atexit`` functions, last registered first (``import bpy`` registers
``addon_utils.disable_all``, so every enabled add-on's ``unregister`` runs there, after any
function registered later); then Python clears its modules, and clearing ``bpy``'s calls
``WM_exit_ex``, which ends the GPU module (``GPU_exit``); then a last garbage collection frees
what reference cycles still held.  A ``gpu`` object freed there, or by a module cleared after
``bpy``, is freed on a dead GPU module: the SIGSEGV at exit (code 139) of issue 12.

Each child (this file with ``--child``) installs the zip as a user would, F12-renders with
every technique, renders a short animation, and ends without disabling anything.  Two
``atexit`` probes watch the shutdown:

- ``after_addon_exit``: registered after ``import bpy`` and before the add-on is enabled, so
  it runs after the add-on's own exit function and before ``disable_all``: the add-on's GPU
  caches must be empty there already, and the GPU module alive (a texture can be made);
- ``last_atexit``: registered before ``import bpy``, so it runs last, after ``disable_all``
  (the add-on is disabled by then) and just before the module clearing: still nothing cached.

On this project's machines the old code's children exited 0 too (the old code happened to
free its module caches before ``bpy``'s module went, and no use-after-free crashed here); the
probes are what fail on it (9 shaders, 5 batches and 2 textures alive at both probes).  The
same children cover a file load between renders (``load_pre`` frees) and disabling the add-on
(``unregister`` frees); one more runs the command line's path (``scripts/render.py``: the
first renderer adds the core's exit function).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PKG = "bl_ext.user_default.shadow_toolkit"


def _held() -> dict:
    """GPU objects the installed add-on's modules hold now (read from ``sys.modules``)."""
    mods = {n[len(PKG) + 1 :]: m for n, m in list(sys.modules.items()) if n.startswith(PKG + ".") and m}
    held = {}
    gpu_util = mods.get("shadow_addon.core.gpu_util")
    if gpu_util is not None:
        held["shaders"] = len(getattr(gpu_util, "_SHADERS", {}))
        held["fullscreen_batches"] = len(getattr(gpu_util, "_FULLSCREEN", {}))
        if hasattr(gpu_util, "cached_objects"):
            held.update({f"cache:{k}": v for k, v in gpu_util.cached_objects().items()})
    composite = mods.get("shadow_addon.passes.composite")
    if composite is not None:
        held["dummy_textures"] = len(getattr(composite, "_DUMMY", {}))
    state = mods.get("shadow_addon.blender.state")
    if state is not None:
        held["overlay_renderers"] = len(state.STATE.renderers)
        job = getattr(state, "RENDER_JOB", None)
        held["render_job"] = 0 if job is None else len(job)
    return held


def _child(zip_path: str, out_dir: str, mode: str) -> None:
    import atexit

    rec: dict = {"steps": []}

    def enabled():
        mod = sys.modules.get(PKG)
        return bool(mod and mod.__dict__.get("__addon_enabled__"))

    def last_atexit():
        rec["last_atexit"] = _held()
        rec["enabled_at_last_atexit"] = enabled()
        with open(os.path.join(out_dir, "record.json"), "w") as fh:
            json.dump(rec, fh, indent=1)

    atexit.register(last_atexit)  # before bpy's disable_all: runs after it

    import bpy

    def after_addon_exit():
        rec["after_addon_exit"] = _held()
        rec["enabled_at_after_addon_exit"] = enabled()
        import gpu

        try:
            tex = gpu.types.GPUTexture((2, 2), format="RGBA16F")
            rec["gpu_alive_after_addon_exit"] = tex.width == 2
            del tex
        except Exception as exc:  # noqa: BLE001 - recorded
            rec["gpu_alive_after_addon_exit"] = str(exc)

    atexit.register(after_addon_exit)  # before the add-on's: runs after it, before disable_all

    assert bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True) == {
        "FINISHED"
    }

    def demo_scene():
        for o in list(bpy.data.objects):
            bpy.data.objects.remove(o)
        bpy.ops.shadowtk.add_demo_scene()
        s = bpy.context.scene
        s.render.resolution_x, s.render.resolution_y, s.render.resolution_percentage = 64, 48, 100
        s.render.engine = "SHADOW_TOOLKIT"
        s.render.image_settings.file_format = "PNG"
        return s

    def render_all(tag):
        s = demo_scene()
        items = [i.identifier for i in s.shadow_toolkit.bl_rna.properties["technique"].enum_items]
        for tech in items:
            s.shadow_toolkit.technique = tech
            s.render.filepath = os.path.join(out_dir, f"{tag}_{tech}.png")
            bpy.ops.render.render(write_still=True)
            rec["steps"].append(f"{tag}:{tech}")
        s.shadow_toolkit.technique = items[-1]
        s.frame_start, s.frame_end = 1, 2
        s.render.filepath = os.path.join(out_dir, f"{tag}_anim_")
        bpy.ops.render.render(animation=True)
        rec["steps"].append(f"{tag}:animation")

    render_all("first")
    if mode == "homefile":
        bpy.ops.wm.read_homefile()
        rec["held_after_load"] = _held()  # load_pre freed everything
        render_all("second")
    rec["held_after_renders"] = _held()
    if mode == "disable":
        bpy.ops.preferences.addon_disable(module=PKG)
        rec["held_after_disable"] = _held()  # unregister freed everything
    rec["files"] = sorted(os.listdir(out_dir))
    # the script ends here: nothing is disabled or freed by hand


def _cli_child(out_dir: str) -> None:
    """``scripts/render.py``'s path: the command line renders, then the process ends."""
    import atexit

    rec: dict = {}

    def last_atexit():
        from shadow_addon.core import gpu_util

        rec["last_atexit"] = gpu_util.cached_objects()
        with open(os.path.join(out_dir, "record.json"), "w") as fh:
            json.dump(rec, fh)

    atexit.register(last_atexit)
    sys.path.insert(0, ROOT)
    from shadow_addon.cli import main

    rec["status"] = main(["--technique", "all", "--size", "64x48", "--out", out_dir])
    from shadow_addon.core import gpu_util

    rec["held_at_end_of_script"] = gpu_util.cached_objects()


def _run(tmp_path_factory, mode: str):
    from conftest import run_installed_child

    proc, _out, rec = run_installed_child(__file__, f"exit_{mode}", tmp_path_factory, mode)
    return proc, rec or {}


def _check(proc, rec, tags, disabled=False):
    tail = proc.stdout[-3000:] + proc.stderr[-3000:]
    assert proc.returncode == 0, f"exit code {proc.returncode}\n{tail}"
    techniques = [s for s in rec["steps"] if s.startswith(tags[0] + ":") and not s.endswith(":animation")]
    assert len(techniques) >= 6, rec["steps"]  # none, 3 techniques and 2 combinations
    for tag in tags:
        assert f"{tag}:animation" in rec["steps"]
        assert f"{tag}_anim_0002.png" in rec["files"]
    assert rec["gpu_alive_after_addon_exit"] is True
    # the measured order: the add-on's exit function, then Blender's disable_all, then the rest
    assert rec["enabled_at_after_addon_exit"] is not disabled and not rec["enabled_at_last_atexit"]
    assert any(rec["held_after_renders"].values()), rec["held_after_renders"]  # the probe sees the caches
    for when in ("after_addon_exit", "last_atexit"):
        assert rec[when] and not any(rec[when].values()), (when, rec[when])


def test_command_line_ends_with_nothing_cached_exit_code_0(tmp_path):
    proc = subprocess.run(
        [sys.executable, os.path.abspath(__file__), "--cli-child", str(tmp_path)],
        cwd=str(tmp_path),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    rec = json.loads((tmp_path / "record.json").read_text())
    assert rec["status"] == 0
    assert rec["held_at_end_of_script"]["gpu_util.shaders"] > 0  # what the exit function had to free
    assert not any(rec["last_atexit"].values()), rec["last_atexit"]


def test_free_all_empties_every_cache_and_a_forgotten_renderer_renders_again(gpu_ready):
    from conftest import load_scene

    from shadow_addon.core import gpu_util
    from shadow_addon.render.renderer import Renderer

    scene = load_scene("dodecahedron.obj")
    view = scene.camera.view(64, 48)
    forgotten = Renderer()  # its owner never frees it
    forgotten.render(scene, view)  # no technique: the composite's dummy textures
    before = forgotten.render(scene, view, "ssao+shadow-map").color
    held = gpu_util.cached_objects()
    assert held["gpu_util.shaders"] > 0 and held["composite.dummy_textures"] > 0
    assert held["render.renderers"] >= 1 and forgotten.holds_gpu()
    gpu_util.free_all()
    assert not any(gpu_util.cached_objects().values()), gpu_util.cached_objects()
    assert not forgotten.holds_gpu()
    again = forgotten.render(scene, view, "ssao+shadow-map").color  # rebuilt on demand
    np.testing.assert_array_equal(before, again)
    forgotten.free()
    gpu_util.free_at_exit()
    gpu_util.free_at_exit()
    assert len(gpu_util._AT_EXIT) == 1  # added to atexit once


def test_engine_renders_then_the_script_ends_exit_code_0(tmp_path_factory):
    proc, rec = _run(tmp_path_factory, "plain")
    _check(proc, rec, ["first"])


def test_engine_renders_around_a_file_load_then_ends_exit_code_0(tmp_path_factory):
    proc, rec = _run(tmp_path_factory, "homefile")
    _check(proc, rec, ["first", "second"])
    assert not any(rec["held_after_load"].values()), rec["held_after_load"]


def test_disabling_the_add_on_frees_every_gpu_object(tmp_path_factory):
    proc, rec = _run(tmp_path_factory, "disable")
    _check(proc, rec, ["first"], disabled=True)
    assert rec["held_after_disable"] and not any(rec["held_after_disable"].values()), rec["held_after_disable"]


if __name__ == "__main__" and len(sys.argv) == 5 and sys.argv[1] == "--child":
    _child(*sys.argv[2:5])
if __name__ == "__main__" and len(sys.argv) == 3 and sys.argv[1] == "--cli-child":
    _cli_child(sys.argv[2])
