"""A camera inside a closed mesh (plain numpy): winding numbers, point-triangle distances, the enclosure test."""

from __future__ import annotations

import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from shadow_addon.core.mesh import load_obj  # noqa: E402
from shadow_addon.core.scene import CameraSpec, Light, scene_from_mesh  # noqa: E402
from shadow_addon.core.view import look_at  # noqa: E402
from shadow_addon.passes.shadow_map.enclosure import (  # noqa: E402
    enclosing,
    outside_lights,
    point_triangle_distance,
    winding_number,
)


def _dodecahedron_scene():
    mesh, axes = load_obj(os.path.join(ROOT, "assets", "dodecahedron.obj"))
    return scene_from_mesh(mesh, axes, n_lights=1)


def test_winding_number_is_one_inside_and_zero_outside():
    scene = _dodecahedron_scene()
    obj = scene.objects[0]
    corners = obj.world_positions()[np.asarray(obj.mesh.triangles)]
    centre = corners.reshape(-1, 3).mean(axis=0)
    assert abs(winding_number(centre, corners) - 1.0) < 1e-9
    assert abs(winding_number(centre + 10.0, corners)) < 1e-9
    flipped = corners[:, ::-1]
    assert abs(winding_number(centre, flipped) + 1.0) < 1e-9


def test_point_triangle_distance_inside_on_edges_and_corners():
    tri = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    for point, want in (
        ((0.2, 0.2, 0.5), 0.5),  # above the face
        ((0.5, -1.0, 0.0), 1.0),  # beside an edge
        ((-3.0, -4.0, 0.0), 5.0),  # beyond a corner
        ((1.0, 1.0, 0.0), np.sqrt(0.5)),  # beyond the long edge
    ):
        assert np.isclose(point_triangle_distance(np.array(point), tri)[0], want), point
    line = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]])  # degenerate: its edges
    assert np.isclose(point_triangle_distance(np.array((1.0, 2.0, 0.0)), line)[0], 2.0)


def test_enclosure_needs_the_near_plane_inside_and_picks_the_lights_outside():
    scene = _dodecahedron_scene()
    obj = scene.objects[0]
    world = obj.world_positions()
    eye = (world.min(axis=0) + world.max(axis=0)) / 2.0
    ahead = eye + np.array([1.0, 0.0, 0.0])
    scene.camera = CameraSpec(look_at(eye, ahead), near=0.01)
    assert enclosing(scene, scene.camera.view(64, 48)) == (obj, None)
    scene.camera = CameraSpec(look_at(eye, ahead), near=5.0)  # the near plane far outside the mesh
    assert enclosing(scene, scene.camera.view(64, 48)) == (None, obj)
    scene.camera = CameraSpec(look_at(eye + 10.0, eye), near=0.01)  # outside
    assert enclosing(scene, scene.camera.view(64, 48)) == (None, None)
    lights = [
        Light("sun", (0.0, 0.0, 10.0), (0.0, 0.0, -1.0)),
        Light("point", eye, (0.0, 0.0, -1.0)),
        Light("spot", eye + 10.0, -np.ones(3)),
        Light("point", eye + 10.0, (0.0, 0.0, -1.0), cast_shadow=False),
    ]
    assert outside_lights(lights, obj) == [0, 2]
    assert outside_lights(lights, None) == []
