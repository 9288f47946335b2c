"""SSAO says when the camera is inside a closed mesh (issue 26, item 8): the technique's ``warnings`` name the
mesh there, and stay empty with the camera outside (or inside an open mesh's box, or over the open floor)."""

from __future__ import annotations

import numpy as np
from conftest import load_scene

from shadow_addon.core.scene import camera_from_placement
from shadow_addon.passes.ssao import camera_inside


def _warnings(renderer, scene):
    return renderer.render(scene, scene.camera.view(32, 24), technique="ssao", read_color=False).warnings


def test_camera_inside_a_closed_mesh_warns(renderer):
    scene = load_scene("dodecahedron.obj")  # closed
    assert not any("inside" in w for w in _warnings(renderer, scene))
    eye = scene.center + np.array([0.05, -0.03, 0.02])  # near the middle of the solid
    scene.camera = camera_from_placement(scene.center, scene.radius, pos=eye, target=eye + [1.0, 0.2, 0.0])
    warnings = [w for w in _warnings(renderer, scene) if "inside" in w]
    assert len(warnings) == 1 and "dodecahedron" in warnings[0] and warnings[0].startswith("ssao:")


def test_parity_test_inside_outside_and_open_meshes():
    closed = load_scene("spot.obj")  # closed after welding
    cow = closed.objects[0]
    assert cow.mesh.report.closed
    centre = cow.matrix @ np.append(cow.mesh.positions.mean(axis=0), 1.0)
    assert camera_inside(closed, centre[:3]) in (cow.name, cow.mesh.name)
    assert camera_inside(closed, closed.camera.position) is None  # the default camera, outside
    assert camera_inside(closed, np.array([0.0, 0.0, 0.5]) + [0.0, 0.0, 50.0]) is None
    teapot = load_scene("teapot.obj")  # open: no inside to speak of
    pot = teapot.objects[0]
    assert not pot.mesh.report.closed
    middle = pot.matrix @ np.append(pot.mesh.positions.mean(axis=0), 1.0)
    assert camera_inside(teapot, middle[:3]) is None
