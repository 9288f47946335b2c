"""The full-screen pass helper (``gpu_util.fullscreen_shader`` / ``draw_fullscreen``) and the rule
that a constant Python and GLSL share is declared once, in Python.

The helper builds every full-screen shader of the toolkit (composite, shadow-map visibility,
shadow-volume resolve, the SSAO passes, the overlay blit), so a slot or define it got wrong
would show in every technique; these tests pin it on a tiny target with known values.
"""

from __future__ import annotations

import glob
import os
import re

import numpy as np
import pytest
from conftest import ROOT


def test_push_constant_bytes_follow_std430_and_the_limit_is_checked_before_compiling():
    from shadow_addon.core import gpu_util

    assert gpu_util.push_constant_bytes([("INT", "a"), ("FLOAT", "b"), ("VEC2", "c")]) == 16
    assert gpu_util.push_constant_bytes([("FLOAT", "a"), ("VEC4", "b")]) == 32  # vec4 aligns to 16
    assert gpu_util.push_constant_bytes([("MAT4", "m"), ("VEC3", "v"), ("FLOAT", "f")]) == 80
    assert gpu_util.push_constant_bytes([("FLOAT", "a", 3)]) == 48  # array elements counted at 16 bytes
    too_many = [("MAT4", "a"), ("MAT4", "b"), ("FLOAT", "c")]
    with pytest.raises(ValueError, match="132 bytes of push constants"):
        gpu_util.fullscreen_shader("test_too_many_push_constants", "does/not/exist.glsl", push_constants=too_many)


def test_every_fullscreen_shader_fits_the_push_constant_limit():
    from shadow_addon.core import gpu_util
    from shadow_addon.passes import shadow_map

    for name in shadow_map.FILTERS:
        pcs = shadow_map.visibility_push_constants(name)
        assert gpu_util.push_constant_bytes(pcs) <= gpu_util.PUSH_CONSTANT_LIMIT
    assert "kernel" not in {pc[1] for pc in shadow_map.visibility_push_constants("hard")}


def test_fullscreen_shader_binds_defines_push_constants_samplers_and_uv(gpu_ready, tmp_path, monkeypatch):
    """One draw into a 4x2 RGBA32F target: uv, a define, an int, a float and a sampler all arrive."""
    import gpu

    from shadow_addon.core import gpu_util

    frag = tmp_path / "probe_frag.glsl"
    frag.write_text(
        "void main()\n{\n"
        "  float t = texelFetch(probe, ivec2(0), 0).r;\n"
        "  out_a = vec4(uv.x, float(PROBE_DEFINE) + float(probe_int) + probe_float + t, 0.0, 1.0);\n"
        "}\n"
    )
    monkeypatch.setattr(gpu_util, "SHADER_DIR", str(tmp_path))
    common = os.path.join(tmp_path, "common")
    os.makedirs(common)
    with open(os.path.join(ROOT, "gpu_shaders", gpu_util.FULLSCREEN_VERTEX), encoding="utf-8") as src:
        with open(os.path.join(tmp_path, gpu_util.FULLSCREEN_VERTEX), "w", encoding="utf-8") as dst:
            dst.write(src.read())
    pcs = [("INT", "probe_int"), ("FLOAT", "probe_float")]
    sh = gpu_util.fullscreen_shader(
        "test_fullscreen_probe",
        "probe_frag.glsl",
        defines={"PROBE_DEFINE": 100},
        push_constants=pcs,
        samplers=[("FLOAT_2D", "probe")],
        outputs=[("VEC4", "out_a")],
    )
    tex = gpu.types.GPUTexture((1, 1), format="R32F")
    tex.clear(format="FLOAT", value=(0.25,))
    target = gpu.types.GPUTexture((4, 2), format="RGBA32F")
    fb = gpu.types.GPUFrameBuffer(color_slots=(target,))
    sh.bind()
    gpu_util.set_push_constants(sh, pcs, {"probe_int": 20, "probe_float": 3.5})
    sh.uniform_sampler("probe", tex)
    gpu_util.draw_fullscreen(sh, fb, (4, 2))
    out = gpu_util.read_framebuffer_layer(fb, 4, 2, channels=4)
    assert np.allclose(out[..., 0], [[0.125, 0.375, 0.625, 0.875]] * 2)  # uv.x at pixel centres
    assert np.all(out[..., 1] == 123.75)
    assert gpu_util.fullscreen_shader("test_fullscreen_probe", "ignored.glsl") is sh  # cached by key


def test_shared_constants_are_defined_once_in_python():
    """No ``#define`` in gpu_shaders/ repeats a module constant of the Python package: a value both
    sides need comes from Python (``info.define`` or a generated typedef), so it cannot drift."""
    glsl_defines = set()
    for path in glob.glob(os.path.join(ROOT, "gpu_shaders", "**", "*.glsl"), recursive=True):
        with open(path, encoding="utf-8") as fh:
            glsl_defines |= set(re.findall(r"^\s*#define\s+(\w+)", fh.read(), re.MULTILINE))
    python_constants = set()
    for path in glob.glob(os.path.join(ROOT, "shadow_addon", "**", "*.py"), recursive=True):
        with open(path, encoding="utf-8") as fh:
            python_constants |= set(re.findall(r"^([A-Z][A-Z0-9_]+)\s*=", fh.read(), re.MULTILINE))
    assert glsl_defines and python_constants
    assert not glsl_defines & python_constants


def test_one_fullscreen_vertex_stage_is_shipped():
    from shadow_addon.core import gpu_util

    shaders = os.path.join(ROOT, "gpu_shaders")
    assert os.path.exists(os.path.join(shaders, gpu_util.FULLSCREEN_VERTEX))
    vertex_stages = {os.path.relpath(p, shaders) for p in glob.glob(os.path.join(shaders, "*", "*_vert.glsl"))}
    assert not any("fullscreen" in p or "blit" in p for p in vertex_stages - {gpu_util.FULLSCREEN_VERTEX})
