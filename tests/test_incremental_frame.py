"""bridge/incremental.py's framing of a patched scene: the centre and radius from kept per-object boxes are the ones
``sync.frame_scene`` works out from every object (the kept F12 renders as a fresh read)."""

from __future__ import annotations

import dataclasses

import numpy as np


def _scene(floor_only=False):
    from shadow_addon.core.mesh import floor_mesh
    from shadow_addon.core.scene import CameraSpec, Scene, SceneObject
    from shadow_addon.core.synthetic import sphere
    from shadow_addon.core.view import look_at

    rng = np.random.default_rng(3)
    objs = [SceneObject(floor_mesh(40.0), np.eye(4), checker=0.5)]
    if not floor_only:
        for i in range(30):
            m = np.eye(4)
            m[:3, :3] *= rng.uniform(0.3, 2.0)
            m[:3, 3] = rng.uniform(-15, 15, 3)
            objs.append(SceneObject(sphere(1 + i % 3), m, name=f"s{i}"))
    return Scene(objs, [], CameraSpec(look_at(np.array([0.0, -20.0, 5.0]), np.zeros(3))))


def test_kept_boxes_frame_a_moved_scene_as_frame_scene_does():
    from shadow_addon.bridge.incremental import frame_from_boxes, world_boxes
    from shadow_addon.bridge.sync import frame_scene

    for floor_only in (False, True):
        scene = _scene(floor_only)
        frame_scene(scene)
        boxes = world_boxes(scene.objects)
        k = len(scene.objects) - 1  # the outermost sphere moves far out, then back in: the frame grows and shrinks
        for shift in (40.0, 0.0):
            objects = list(scene.objects)
            m = objects[k].matrix.copy()
            m[0, 3] += shift
            objects[k] = dataclasses.replace(objects[k], matrix=m)
            boxes[k] = world_boxes(objects[k : k + 1])[0]
            patched = dataclasses.replace(scene, objects=objects)
            fresh = dataclasses.replace(scene, objects=list(objects))
            frame_from_boxes(patched, boxes)
            frame_scene(fresh)
            assert np.array_equal(patched.center, fresh.center) and patched.radius == fresh.radius
            if not floor_only and shift:
                assert patched.radius > scene.radius + 10.0  # (the move did change the frame)
