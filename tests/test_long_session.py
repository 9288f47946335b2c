"""Long sessions leak nothing: 1,000 overlay frames while the scene and the view change.

The add-on is registered from source in this process; each frame goes through the overlay's
own ``draw_view`` into an offscreen (there is no window here), as the draw handler would:
an object moves every frame, one is added and one deleted every 100 frames, the technique
changes every 50 frames and the view is resized every 100.  The schedule repeats every 200
frames, so frames 100-200 and the last 100 do the same things: GPU bytes held by the
renderer (targets and the techniques' textures and buffers), the count of cached GPU
resources and Python's allocated memory blocks must then agree within 1 %.
"""

from __future__ import annotations

import gc
import sys

import numpy as np
import pytest

FRAMES = 1000
SIZES = ((48, 36), (40, 30))
TECHNIQUES = ("shadow-map", "ssao+shadow-volume", "shadow-volume", "ssao+shadow-map")
"""Four techniques, 50 frames each: one round every 200 frames, in step with the resizes."""


def _add_cube(scene, i):
    import bmesh
    import bpy

    me = bpy.data.meshes.new(f"soak{i}")
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=0.3)
    bm.to_mesh(me)
    bm.free()
    obj = bpy.data.objects.new(f"soak{i}", me)
    obj.location = (0.8, -0.6, 0.15)
    scene.collection.objects.link(obj)
    return obj


@pytest.mark.slow
def test_a_thousand_overlay_frames_hold_steady(gpu_ready):
    import bpy
    import gpu

    from shadow_addon import blender
    from shadow_addon.blender import overlay, state

    bpy.ops.wm.read_factory_settings(use_empty=True)
    blender.register()
    offscreens = {}
    try:
        scene = bpy.context.scene
        assert bpy.ops.shadowtk.add_demo_scene(lights=2) == {"FINISHED"}
        shape = bpy.data.objects["ShadowTK Dodecahedron"]
        cam = scene.camera
        offscreens = {s: gpu.types.GPUOffScreen(*s) for s in SIZES}
        extra, gpu_bytes, items, blocks, errors = [], [], [], [], []
        for i in range(FRAMES):
            phase = i % 200
            scene.shadow_toolkit.technique = TECHNIQUES[(i // 50) % len(TECHNIQUES)]
            shape.location.x = 0.05 * np.sin(0.3 * i)
            if phase in (10, 110):
                extra.append(_add_cube(scene, i))
            if phase in (60, 160) and extra:
                gone = extra.pop(0)
                me = gone.data
                bpy.data.objects.remove(gone)
                bpy.data.meshes.remove(me)
            size = SIZES[(i // 100) % 2]
            depsgraph = bpy.context.evaluated_depsgraph_get()
            proj = cam.calc_matrix_camera(depsgraph, x=size[0], y=size[1])
            with offscreens[size].bind():
                ok = overlay.draw_view(
                    scene, depsgraph, *size, cam.matrix_world.inverted(), proj, key=1, mode="REPLACE"
                )
            if not ok:
                errors.append((i, state.STATE.error))
            gpu_bytes.append(state.STATE.last_info.get("gpu_bytes", 0))
            items.append(state.STATE.last_info.get("cached_items", 0))
            if i % 10 == 0:
                gc.collect()
            blocks.append(sys.getallocatedblocks())
        assert errors == []
        assert len(state.STATE.renderers) <= state.MAX_RENDERERS
        for series, name in ((gpu_bytes, "GPU bytes"), (items, "cached GPU resources"), (blocks, "Python blocks")):
            early, late = np.mean(series[100:200]), np.mean(series[-100:])
            assert early > 0, name
            assert abs(late - early) <= 0.01 * early, (name, early, late)
    finally:
        for off in offscreens.values():
            off.free()
        blender.unregister()
        bpy.ops.wm.read_factory_settings(use_empty=True)
    from shadow_addon.core import gpu_util

    assert sum(gpu_util.cached_objects().values()) == 0  # disabling freed every GPU object
