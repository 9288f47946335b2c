"""Core Scene -> Blender objects (used by the peers, the demo scene and the floor operator)."""

from __future__ import annotations

import numpy as np
from conftest import load_scene

from shadow_addon.core.scene import light_from_placement


def test_cycles_sees_the_same_scene(renderer):
    """Same checker parity, same framing, same light level: Cycles against our bare render."""
    from shadow_addon.reference.peers import PeerScene

    scene = load_scene("dodecahedron.obj")
    scene.lights = [light_from_placement("sun", scene.center, scene.radius, elev=90, azim=0)]
    scene.ambient = np.zeros(3)
    w, h = 96, 72
    ours = renderer.render(scene, scene.camera.view(w, h), passes=True)
    with PeerScene(scene, w, h) as peer:
        cycles, _ = peer.frame("cycles", samples=4)
    hit = np.isfinite(ours.passes["position"][..., 0])
    a, b = ours.color[..., :3].mean(-1), cycles[..., :3].mean(-1)
    floor = hit & (np.abs(ours.passes["position"][..., 2]) < 1e-4)
    light_ours, light_cycles = a > np.median(a[floor]), b > np.median(b[floor])
    assert (light_ours[floor] == light_cycles[floor]).mean() > 0.9  # checker cells line up, not inverted
    assert (b[~hit] < 0.01).mean() > 0.97 and (b[hit] > 0.0).mean() > 0.95  # same silhouette: camera matches
    ratio = np.median(b[hit & (a > 0.05)] / a[hit & (a > 0.05)])
    assert 0.8 < ratio < 1.25  # light units converted both ways


def test_build_and_remove_leave_the_file_as_it_was(gpu_ready):
    import bpy

    from shadow_addon.bridge import scene_build

    scene = load_scene("dodecahedron.obj")
    counts = lambda: (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.lights), len(bpy.data.materials))  # noqa: E731
    before = counts()
    bl = bpy.data.scenes.new("t_build")
    try:
        made = scene_build.build(scene, bl, 64, 48)
        assert len(made["objects"]) == 2 and len(made["lights"]) == 3 and bl.camera == made["camera"]
        me = made["objects"][0].data
        assert len(me.polygons) == len(scene.objects[0].mesh.triangles)
        scene_build.remove(made)
    finally:
        bpy.data.scenes.remove(bl)
    assert counts() == before
