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

PUSH_CONSTANT_CASES = [
    ([("INT", "a"), ("FLOAT", "b"), ("VEC2", "c")], 24),
    ([("FLOAT", "a"), ("VEC4", "b")], 32),
    ([("MAT4", "m"), ("VEC3", "v"), ("FLOAT", "f")], 104),
    ([("FLOAT", "a", 3)], 24),
    ([("MAT4", "a"), ("MAT4", "b"), ("FLOAT", "c")], 136),
    ([("MAT4", "m"), ("VEC3", "a"), ("FLOAT", "b"), ("VEC3", "c"), ("INT", "d")], 136),
    ([("VEC3", "a"), ("VEC3", "b"), ("MAT4", "m"), ("FLOAT", "c"), ("INT", "d")], 112),
]


def _blender_push_constant_report(push_constants, capfd) -> str:
    """What Blender prints while these push constants are declared (its own 128-byte check)."""
    import ctypes

    import gpu

    capfd.readouterr()
    info = gpu.types.GPUShaderCreateInfo()
    for pc in push_constants:
        info.push_constant(*pc)
    ctypes.CDLL(None).fflush(None)  # Blender prints with C stdio
    return capfd.readouterr().out


@pytest.mark.parametrize("push_constants, size", PUSH_CONSTANT_CASES)
def test_push_constant_bytes_count_as_blender_does(gpu_ready, capfd, push_constants, size):
    """push_constant_bytes is Blender's own sum: Blender complains exactly when it passes 128."""
    from shadow_addon.core import gpu_util

    assert gpu_util.push_constant_bytes(push_constants) == size
    report = _blender_push_constant_report(push_constants, capfd)
    if size > gpu_util.PUSH_CONSTANT_LIMIT:
        assert f"reach {size} bytes" in report
    else:
        assert "Push constants" not in report


def test_fullscreen_shader_refuses_push_constants_over_the_limit_before_compiling():
    from shadow_addon.core import gpu_util

    too_many = [("MAT4", "a"), ("MAT4", "b"), ("FLOAT", "c")]
    with pytest.raises(ValueError, match="136 bytes of push constants"):
        gpu_util.fullscreen_shader("test_too_many_push_constants", "does/not/exist.glsl", push_constants=too_many)


def test_every_declared_push_constant_list_fits_blenders_limit():
    """Every shader's settings, counted as Blender counts them (see the test above)."""
    from shadow_addon.core import gpu_util
    from shadow_addon.passes import composite, gbuffer, shadow_map, ssao

    lists = {"composite": composite.PUSH_CONSTANTS, "gbuffer": gbuffer.PUSH_CONSTANTS}
    lists["shadow_map_depth"] = shadow_map.DEPTH_PUSH_CONSTANTS
    lists.update({f"visibility_{f}": shadow_map.visibility_push_constants(f) for f in shadow_map.FILTERS})
    lists.update({f"ssao_{stage}": pcs for stage, pcs in ssao.PUSH_CONSTANTS.items()})
    for name, pcs in lists.items():
        assert gpu_util.push_constant_bytes(pcs) <= gpu_util.PUSH_CONSTANT_LIMIT, name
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
