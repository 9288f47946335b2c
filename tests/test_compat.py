"""The Blender version matrix: what differs between 4.2 LTS, 4.5 LTS and 5.0 lives in ``core.compat``.

Every test here runs on each release of the matrix (``make test``: the whole suite on 5.0.1,
``-m lts`` on 4.2.23 and 4.5.17), so a difference that moves breaks a test, not a render.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
import warnings

import numpy as np
import pytest
from conftest import ROOT

pytestmark = pytest.mark.lts


def _version(text: str) -> tuple[int, ...]:
    return tuple(int(p) for p in text.split("."))


def test_layer_attachment_targets_each_layer_of_colour_and_depth_arrays(gpu_ready):
    import gpu

    from shadow_addon.core import compat, gpu_util

    colour = gpu.types.GPUTexture((4, 3), layers=3, format="R16F")
    depth = gpu.types.GPUTexture((4, 3), layers=3, format="DEPTH_COMPONENT32F")
    c_fbs = [gpu.types.GPUFrameBuffer(color_slots=(compat.layer_attachment(colour, i),)) for i in range(3)]
    d_fbs = [gpu.types.GPUFrameBuffer(depth_slot=compat.layer_attachment(depth, i)) for i in range(3)]
    for i in range(3):
        with c_fbs[i].bind():
            c_fbs[i].clear(color=(i + 1.0, 0.0, 0.0, 1.0))
        with d_fbs[i].bind():
            d_fbs[i].clear(depth=0.25 * (i + 1))
    for i in range(3):
        assert np.all(gpu_util.read_framebuffer_layer(c_fbs[i], 4, 3) == i + 1.0)
        with d_fbs[i].bind():
            d = gpu_util.buffer_to_numpy(d_fbs[i].read_depth(0, 0, 4, 3))
        assert np.allclose(d, 0.25 * (i + 1))


def test_engine_ids_name_engines_of_this_blender():
    import bpy

    from shadow_addon.core import compat

    known = bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items.keys()
    assert compat.engine_id("BLENDER_EEVEE") in known
    assert compat.engine_id("CYCLES") == "CYCLES"


def test_manifest_minimum_is_the_oldest_tested_release_and_the_readme_names_them():
    from shadow_addon.core import compat

    with open(os.path.join(ROOT, "blender_manifest.toml"), "rb") as fh:
        manifest = tomllib.load(fh)
    assert _version(manifest["blender_version_min"]) == compat.MIN_VERSION == min(compat.TESTED_VERSIONS)
    assert compat.blender_version() >= compat.MIN_VERSION
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as fh:
        readme = fh.read()
    for v in compat.TESTED_VERSIONS:
        assert ".".join(map(str, v)) in readme
    with open(os.path.join(ROOT, "Makefile"), encoding="utf-8") as fh:
        lts = re.search(r"^LTS_VERSIONS \?= (.*)$", fh.read(), re.M).group(1).split()
    assert sorted(lts) == sorted(".".join(map(str, v[:2])) for v in compat.TESTED_VERSIONS[:-1])
    for v in compat.TESTED_VERSIONS[:-1]:
        with open(os.path.join(ROOT, f"requirements-{v[0]}.{v[1]}.txt"), encoding="utf-8") as fh:
            assert f"bpy=={'.'.join(map(str, v))}" in fh.read()


def test_only_the_compat_module_asks_for_the_blender_version():
    asks = re.compile(r"bpy\.app\.version(?!_string)\b")
    found = []
    for base, _dirs, names in os.walk(os.path.join(ROOT, "shadow_addon")):
        for name in names:
            if name.endswith(".py") and name != "compat.py":
                with open(os.path.join(base, name), encoding="utf-8") as fh:
                    found += [f"{name}:{i}" for i, line in enumerate(fh, 1) if asks.search(line)]
    assert found == []


def test_an_older_blender_gets_a_clear_message_when_enabling(monkeypatch):
    from shadow_addon import blender
    from shadow_addon.core import compat

    assert compat.version_problem() is None
    monkeypatch.setattr(compat, "blender_version", lambda: (4, 1, 1))
    with pytest.raises(RuntimeError) as err:
        blender.register()
    need = ".".join(map(str, compat.MIN_VERSION))
    assert f"needs Blender {need} or newer" in str(err.value) and "this is Blender 4.1.1" in str(err.value)
    assert blender._registered == []


def test_deprecation_warnings_from_the_toolkit_are_errors(gpu_ready):
    """``pyproject.toml`` turns DeprecationWarnings raised in ``shadow_addon`` modules into errors."""
    import gpu

    with pytest.raises(DeprecationWarning):
        warnings.warn_explicit("old call", DeprecationWarning, "compat.py", 1, module="shadow_addon.core.compat")
    with pytest.warns(DeprecationWarning):  # not the toolkit's: stays a warning
        warnings.warn_explicit("old call", DeprecationWarning, "elsewhere.py", 1, module="elsewhere")

    # A call Blender 5.0 deprecates (``UINT_24_8``), made from code whose module is the toolkit's.
    tex = gpu.types.GPUTexture((1, 1), format="DEPTH_COMPONENT32F")
    fb = gpu.types.GPUFrameBuffer(depth_slot=tex)
    source = 'with fb.bind():\n    fb.read_color(0, 0, 1, 1, 1, 0, "UINT_24_8")\n'
    call = compile(source, "shadow_addon/probe.py", "exec")
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        exec(call, {"__name__": "elsewhere", "fb": fb})
    if not any(issubclass(w.category, DeprecationWarning) for w in seen):
        pytest.skip("this Blender does not deprecate UINT_24_8")
    with pytest.raises(Exception) as err:  # noqa: B017 - Blender wraps the raised warning in a SystemError
        exec(call, {"__name__": "shadow_addon.probe", "fb": fb})
    raised = err.value if isinstance(err.value, DeprecationWarning) else err.value.__cause__
    assert isinstance(raised, DeprecationWarning) and "UINT_24_8" in str(raised)


def test_render_script_renders_every_technique_in_a_fresh_process(tmp_path):
    """``scripts/render.py --technique all``: the command the issue names, on this Blender."""
    proc = subprocess.run(
        [sys.executable, os.path.join(ROOT, "scripts", "render.py"), "--technique", "all", "--size", "160x120"]
        + ["--out", str(tmp_path), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == ""
    pngs = sorted(p for p in os.listdir(tmp_path) if p.endswith(".png"))
    techniques = ("shadow-map", "shadow-map+ssao", "shadow-volume", "shadow-volume+ssao", "ssao")
    assert pngs == sorted(f"default_{t}.png" for t in techniques)
