"""Orbiting a viewport: a redraw where only the view moved reads nothing from Blender and redoes no light's work.

The add-on is registered from source in this process and each frame goes through the overlay's own ``draw_view``
into an offscreen, as the draw handler would (tests/gui/ does the same in a real window).  A view turned about the
scene reuses the last request's scene (``overlay.REQUEST_STATS``), the shadow maps' depth pass and the shadow volumes'
light-space volumes, and draws what a fresh overlay state draws for that view; moving an object reads the scene
again.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

W, H = 64, 48


@pytest.fixture
def demo(gpu_ready):
    import bpy

    from shadow_addon import blender

    bpy.ops.wm.read_factory_settings(use_empty=True)
    blender.register()
    try:
        assert bpy.ops.shadowtk.add_demo_scene(lights=2) == {"FINISHED"}
        bpy.context.scene.shadow_toolkit.navigate_scale = 1.0  # every frame full size: comparable to a fresh one
        yield bpy.context.scene
    finally:
        blender.unregister()
        bpy.ops.wm.read_factory_settings(use_empty=True)


def _draw(scene, degrees: float, key=1):
    """The overlay's REPLACE picture of the camera's view turned ``degrees`` about the world's z axis."""
    import bpy
    import gpu
    from mathutils import Matrix

    from shadow_addon.blender import overlay, state

    depsgraph = bpy.context.evaluated_depsgraph_get()
    cam = scene.camera
    view = cam.matrix_world.inverted() @ Matrix.Rotation(math.radians(degrees), 4, "Z")
    proj = cam.calc_matrix_camera(depsgraph, x=W, y=H)
    off = gpu.types.GPUOffScreen(W, H)
    try:
        with off.bind():
            assert overlay.draw_view(scene, depsgraph, W, H, view, proj, key=key, mode="REPLACE"), state.STATE.error
        buf = off.texture_color.read()
        return np.asarray(buf).ravel(order="F").reshape(buf.dimensions).copy()
    finally:
        off.free()


def _fresh(scene, degrees: float):
    """The same view drawn by an overlay that kept nothing (its renderers, requests and meshes freed)."""
    from shadow_addon.blender import overlay, state

    state.STATE.free()
    overlay._REQUESTS.clear()
    return _draw(scene, degrees, key=2)


@pytest.mark.parametrize("technique", ["shadow-map", "shadow-volume"])
def test_an_orbit_step_reuses_the_request_and_every_light(demo, technique):
    import bpy

    from shadow_addon.blender import overlay, state

    demo.shadow_toolkit.technique = technique
    _draw(demo, 0.0)
    stats = overlay.REQUEST_STATS
    reads, reused = state.STATE.sync.stats["mesh_reads"], stats["reused"]
    tech = state.STATE.renderers[1].technique(technique)
    before = dict(tech.counters)
    for step, degrees in enumerate((2.0, 4.0), start=1):
        img = _draw(demo, degrees)
        assert stats["reused"] == reused + step
        assert state.STATE.sync.stats["mesh_reads"] == reads
        if technique == "shadow-map":
            assert tech.counters["depth_passes"] == before["depth_passes"]
            assert tech.counters["depth_reused"] == before["depth_reused"] + step
        else:
            assert tech.counters["volumes_planned"] == before["volumes_planned"]
            assert tech.counters["volumes_reused"] > before["volumes_reused"]
    assert np.array_equal(img, _fresh(demo, 4.0))
    # an object moved: the next redraw reads the scene again and the picture follows it
    _draw(demo, 4.0)
    reused = stats["reused"]
    bpy.data.objects["ShadowTK Dodecahedron"].location.x += 0.3
    bpy.context.view_layer.update()  # runs the depsgraph_update_post handler, as Blender does after an edit
    moved = _draw(demo, 6.0)
    assert stats["reused"] == reused
    assert not np.array_equal(moved, img)
    assert np.array_equal(moved, _fresh(demo, 6.0))
