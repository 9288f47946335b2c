"""The shader-interface declarations (plain numpy, no GPU): std140 offsets, GLSL text, push constants, defines."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from shadow_addon.core.settings import Setting
from shadow_addon.core.shader_iface import (
    Field,
    PushConstants,
    Struct,
    Uniform,
    glsl_typedefs,
    setting_defines,
    setting_uniforms,
)


def test_std140_offsets_follow_the_rules():
    s = Struct(
        "S",
        [
            Field("float", "a"),
            Field("vec3", "b"),  # aligned to 16
            Field("float", "c"),  # fits after the vec3's 12 bytes
            Field("vec2", "d"),  # aligned to 8
            Field("mat4", "m"),  # aligned to 16
            Field("ivec4", "arr", count=3),
            Field("int", "tail"),
        ],
    )
    offsets = {name: s.offset(name) for name in s.dtype.names}
    assert offsets == {"a": 0, "b": 16, "c": 28, "d": 32, "m": 48, "arr": 112, "tail": 160}
    assert s.dtype.itemsize == 176  # rounded up to 16


def test_nested_struct_arrays_pack_like_hand_offsets():
    inner = Struct("Inner", [Field("mat4", "m"), Field("vec4", "v"), Field("float", "x"), Field("int", "i")])
    outer = Struct("Outer", [Field(inner, "items", count=4, count_name="N"), Field("ivec4", "ids", count=2)])
    assert inner.dtype.itemsize == 96
    block = outer.zeros()
    m = np.arange(16, dtype=np.float32).reshape(4, 4)
    block["items"][2]["m"] = m.T  # a mat4 field holds columns
    block["items"][2]["i"] = 7
    block["ids"][1] = (1, 2, 3, 4)
    raw = np.frombuffer(block.tobytes(), np.uint8)
    floats = raw[2 * 96 : 2 * 96 + 64].view(np.float32)
    assert np.array_equal(floats, m.T.reshape(-1))  # column-major, as GLSL reads it
    assert raw[2 * 96 + 84 : 2 * 96 + 88].view(np.int32)[0] == 7
    assert np.array_equal(raw[4 * 96 + 16 : 4 * 96 + 32].view(np.int32), [1, 2, 3, 4])


def test_glsl_text_declares_nested_structs_once_with_defines():
    inner = Struct("Inner", [Field("vec4", "v", "a comment")], defines={"N": 8})
    outer = Struct("Outer", [Field(inner, "items", count=8, count_name="N")])
    text = glsl_typedefs(outer, inner)
    assert text.count("struct Inner {") == 1 and text.index("struct Inner") < text.index("struct Outer")
    assert text.startswith("#define N 8\n")
    assert "  Inner items[N];" in text and "vec4 v; /* a comment */" in text


def test_scalar_arrays_are_refused():
    with pytest.raises(ValueError, match="padded to 16 bytes"):
        Struct("Bad", [Field("float", "weights", count=4)])


SETTINGS = (
    Setting("kernel", 5, "filter width", glsl="INT"),
    Setting("filter", "pcf", "the filter", choices=("hard", "pcf", "pcss"), define="FILTER"),
    Setting("bias", 0.5, "depth bias", glsl="FLOAT", uniform="bias_constant"),
    Setting("ui_only", True, "not in any shader"),
)


def test_push_constants_and_values_come_from_the_setting_rows():
    u = setting_uniforms(SETTINGS)
    assert set(u) == {"kernel", "bias"}
    pcs = PushConstants(Uniform("INT", "light_index", "the light"), u["kernel"], u["bias"])
    assert list(pcs) == [("INT", "light_index"), ("INT", "kernel"), ("FLOAT", "bias_constant")]
    values = pcs.values({"kernel": 3, "bias": 0.25, "filter": "pcf"}, light_index=2)
    assert values == {"light_index": 2, "kernel": 3, "bias_constant": 0.25}
    assert list(pcs.without("kernel")) == [("INT", "light_index"), ("FLOAT", "bias_constant")]
    assert pcs.renamed("light_index", "light_first").names == ("light_first", "kernel", "bias_constant")
    with pytest.raises(KeyError, match="light_index"):
        pcs.values({"kernel": 3, "bias": 0.25})
    with pytest.raises(ValueError, match="twice"):
        PushConstants(u["kernel"], u["kernel"])


def test_defines_carry_choice_codes():
    d = setting_defines(SETTINGS, {"filter": "pcss", "kernel": 5, "bias": 0.5, "ui_only": True})
    assert d == {"FILTER": 2, "FILTER_HARD": 0, "FILTER_PCF": 1, "FILTER_PCSS": 2}


def test_imports_without_blender():
    """The declarations are plain data: importable with bpy, gpu, mathutils and bmesh unavailable."""
    code = (
        "import sys\n"
        "for m in ('bpy', 'gpu', 'mathutils', 'bmesh'): sys.modules[m] = None\n"
        "import shadow_addon.core.shader_iface, shadow_addon.core.settings\n"
        "print('ok')\n"
    )
    from tests.conftest import ROOT

    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
