"""Shadow volumes' shader interface, declared once (no Blender): the VolumeBlock's packing against
hand-counted std140 offsets, and the GLSL stages reading only names the declarations make."""

from __future__ import annotations

import glob
import os
import re

import numpy as np

from shadow_addon.passes.shadow_volume import interface as iface
from shadow_addon.passes.shadow_volume.planning import CLIP_PLANES
from tests.conftest import ROOT

SHADERS = os.path.join(ROOT, "gpu_shaders", "shadow_volume")


def hand_packed(mvp, depth_obj, depth_world, light, tolerance, orientation, bias, mode, records, front, clip):
    """The block as the technique packed it by hand before it was declared: std140 counted on paper
    (mat4 columns at 0, three vec4 at 64/80/96, three floats from 112, the ints from 124, two
    pad ints, the planes at 144)."""
    floats = np.concatenate(
        [
            np.asarray(mvp, np.float32).T.reshape(-1),
            np.asarray(depth_obj, np.float32),
            np.asarray(depth_world, np.float32),
            np.asarray(light, np.float32),
            np.array([tolerance, orientation, bias], np.float32),
        ]
    )
    ints = np.array([mode, records, int(front), 0, 0], np.int32)
    return floats.tobytes() + ints.tobytes() + np.asarray(clip, np.float32).tobytes()


def test_volume_block_packs_as_the_hand_counted_layout():
    rng = np.random.default_rng(5)
    mvp, clip = rng.normal(size=(4, 4)), rng.normal(size=(CLIP_PLANES, 4))
    d_obj, d_world, light = rng.normal(size=4), rng.normal(size=4), rng.normal(size=4)
    scene = dict(mvp=mvp, depth_obj=d_obj, depth_world=d_world, light=light, plane_tolerance=1e-5)
    got = iface.volume_block(
        **scene,
        orientation=-1.0,
        depth_bias=3e-4,
        count_mode=iface.COUNT_ZPASS,
        edge_records=12345,
        front_only=True,
        clip_planes=clip,
    )
    want = hand_packed(mvp, d_obj, d_world, light, 1e-5, -1.0, 3e-4, iface.COUNT_ZPASS, 12345, True, clip)
    assert len(got) == 240 and got == want
    unclipped = iface.volume_block(
        **scene, orientation=1.0, depth_bias=0.0, count_mode=iface.COUNT_ZFAIL, edge_records=0, front_only=False
    )
    assert unclipped[144:] == bytes(96)  # no clip planes: zero


def test_glsl_reads_only_declared_block_fields_push_constants_and_samplers():
    text = {os.path.basename(p): open(p, encoding="utf-8").read() for p in glob.glob(os.path.join(SHADERS, "*.glsl"))}
    block = set(iface.VOLUME_BLOCK.dtype.names)
    read = {name for src in text.values() for name in re.findall(r"\bvol\.(\w+)", src)}
    assert read and read <= block, read - block
    assert block - read == set()  # every field is read by some stage
    declared_text = iface.VOLUME_BLOCK.glsl()
    assert declared_text.startswith(f"#define CLIP_PLANES {CLIP_PLANES}\n")
    for name in block:
        assert re.search(rf"\b{name}\b", declared_text)
    stages = {  # push constants and samplers of each shader -> the stages it is built from
        "volume": (iface.VOLUME_PUSH_CONSTANTS, iface.VOLUME_SAMPLERS, ("volume_vert.glsl", "volume_frag.glsl")),
        "sign": ((), iface.SIGN_SAMPLERS, ("sign_vert.glsl",)),
        "silhouette": (
            iface.SILHOUETTE_PUSH_CONSTANTS,
            iface.SILHOUETTE_SAMPLERS,
            ("silhouette_vert.glsl", "volume_frag.glsl"),
        ),
        "resolve": (iface.RESOLVE_PUSH_CONSTANTS, iface.RESOLVE_SAMPLERS, ("resolve_frag.glsl",)),
    }
    for shader, (pcs, samplers, files) in stages.items():
        src = "".join(text[f] for f in files)
        names = [u.name for u in getattr(pcs, "uniforms", ())] + list(samplers)
        missing = [n for n in names if not re.search(rf"\b{n}\b", src)]
        assert not missing, (shader, missing)
    assert [u.name for u in iface.SILHOUETTE_PUSH_CONSTANTS.uniforms] == ["group_weight"]


def test_shared_constants_reach_glsl_as_defines_only():
    """The counting modes, data-texture layout and threshold are defines from Python; no stage
    writes a value of its own for them."""
    defines = {**iface.COUNTING_DEFINES, **iface.DATA_DEFINES, **iface.RESOLVE_DEFINES, "CLIP_PLANES": CLIP_PLANES}
    used = set()
    for path in glob.glob(os.path.join(SHADERS, "*.glsl")):
        src = open(path, encoding="utf-8").read()
        assert not re.findall(r"^\s*#define\s+(\w+)", src, re.MULTILINE), path
        used |= {name for name in defines if re.search(rf"\b{name}\b", re.sub(r"/\*.*?\*/", "", src, flags=re.S))}
    # CLIP_PLANES sizes the block's array (in its typedef); COUNT_FOG is volume_frag's last branch (else)
    assert used == set(defines) - {"CLIP_PLANES", "COUNT_FOG"}
    assert iface.DATA_WIDTH == 1 << iface.DATA_SHIFT
    assert sorted(iface.COUNTING_DEFINES.values()) == [0, 1, 2]
