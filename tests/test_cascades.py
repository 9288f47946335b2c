"""Cascaded shadow maps for suns over large scenes, against the exact ray-cast oracle (issue 23).

The scene: 49 meshes (the test assets in turn, each normalised to bounding radius 1) on a
7 x 7 grid 8 m apart, on a 60 m checker floor, under one sun; the camera stands 2.5 m above one
corner of the grid and looks across it, so it sees meshes 3 m and 50 m away.  One map fitted to
every caster spreads its texels over 50 m; cascades give the near part of the view its own.
"""

from __future__ import annotations

import os

import numpy as np
from conftest import asset

W, H = 640, 480
GRID, SPACING, FLOOR = 7, 8.0, 60.0
MESHES = ("dodecahedron", "fandisk", "spot", "teapot", "suzanne", "stanford-bunny", "rocker-arm")


def large_floor_scene(elev: float = 30.0, azim: float = 35.0, scale: float = 1.0, eye=(-28.0, -28.0, 2.0)):
    """49 meshes on a 60 m floor under a sun, the camera low at one corner looking across."""
    from shadow_addon.core.mesh import floor_mesh, load_obj
    from shadow_addon.core.scene import (
        CHECKER_SIZE_RADII,
        Light,
        Scene,
        SceneObject,
        camera_from_placement,
        normalising_matrix,
        spherical,
    )

    loaded = [load_obj(asset(f"{name}.obj")) for name in MESHES]
    objects = []
    half = (GRID - 1) * SPACING / 2.0
    for k in range(GRID * GRID):
        mesh, axes = loaded[k % len(loaded)]
        m, _, _ = normalising_matrix(mesh, axes)
        m = np.diag([scale, scale, scale, 1.0]) @ m
        m[:3, 3] += (k % GRID * SPACING - half, k // GRID * SPACING - half, 0.0)
        objects.append(SceneObject(mesh, m, name=f"{mesh.name}{k}"))
    objects.append(SceneObject(floor_mesh(FLOOR), np.eye(4), checker=CHECKER_SIZE_RADII))
    sun = Light("sun", np.zeros(3), -spherical(elev, azim))
    camera = camera_from_placement(np.zeros(3), 1.0, fov=50.0, pos=eye, target=(-half + 6.0, -half + 6.0, 0.0))
    camera.far = 120.0
    return Scene(objects=objects, lights=[sun], camera=camera, center=np.array([0.0, 0.0, 0.5]), radius=1.0)


def fidelity_of(scene, frame):
    """Shadow metrics of the sun's visibility against the oracle, over what it lights (n.l > 0.1)."""
    from shadow_addon.core.scene import light_mask
    from shadow_addon.reference.metrics import shadow_metrics
    from shadow_addon.reference.oracle import Oracle

    pos, nor = frame.passes["position"], frame.passes["normal"]
    light = scene.lights[0]
    mask = light_mask(light, pos, nor, 0.1)
    exact = Oracle(scene).shadow_visibility(pos, nor, light, mask=mask)
    return shadow_metrics(frame.passes["visibility"][0], exact, mask)


TARGET_MISMATCH = 0.002
TARGET_INTERIOR = 0.0001


def render(renderer, scene, settings=None):
    view = scene.camera.view(W, H)
    return renderer.render(scene, view, technique="shadow-map", settings={"shadow-map": settings or {}}, passes=True)


def test_cascades_fit_a_large_floor_to_the_view(renderer):
    """49 meshes on a 60 m floor: the default cascades meet the issue's targets (mismatch <= 0.2 %,
    interior <= 0.01 %), where one map over every caster does not (0.52 % / 0.057 % measured)."""
    scene = large_floor_scene()
    one = render(renderer, scene, {"cascades": 1})
    cascaded = render(renderer, scene)
    info = cascaded.info["shadow-map"]
    assert one.info["shadow-map"]["layouts"] == ["single"]
    assert info["layouts"] == ["cascade"] and info["layers"] == 4
    texels = info["texel_world"][0]
    assert texels == sorted(texels) and texels[0] < one.info["shadow-map"]["texel_world"][0][0] / 4
    m_one, m = fidelity_of(scene, one), fidelity_of(scene, cascaded)
    print(f"\none map:  {m_one}\ncascades: {m}\ntexels (m): {texels}")
    assert m["pixels"] > 100_000 and m["shadowed_fraction"] > 0.03
    assert m_one["mismatch"] > TARGET_MISMATCH and m_one["interior_mismatch"] > TARGET_INTERIOR
    assert m["mismatch"] <= TARGET_MISMATCH and m["interior_mismatch"] <= TARGET_INTERIOR


def test_a_mesh_on_its_floor_keeps_one_map(renderer):
    """The golden scenes (one mesh on its checker floor) see their whole shadow at once: one map."""
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.core.scene import light_from_placement, normalising_matrix, scene_from_mesh

    mesh, axes = load_obj(asset("fandisk.obj"))
    _, centre, radius = normalising_matrix(mesh, axes)
    for elev in (15.0, 50.0):
        scene = scene_from_mesh(mesh, axes, lights=[light_from_placement("sun", centre, radius, elev=elev)])
        assert render(renderer, scene).info["shadow-map"]["layouts"] == ["single"]


def main():
    """``.venv/bin/python tests/test_cascades.py``: the figures of docs/shadow_map.md's cascade table (mismatch
    against the oracle, texels, frame medians of 3 with one map and with cascades interleaved, the bare render)."""
    import sys
    import time

    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from shadow_addon.core.gpu_context import ensure_gpu
    from shadow_addon.render.renderer import Renderer

    ensure_gpu()
    renderer = Renderer()
    try:
        scene = large_floor_scene()
        for count in (1, 4):
            frame = render(renderer, scene, {"cascades": count})
            print(f"cascades={count}", frame.info["shadow-map"]["texel_world"], fidelity_of(scene, frame))
        runs = {"none": [], 1: [], 4: []}
        view = scene.camera.view(W, H)
        for rep in range(4):
            for key in runs:
                settings = {"shadow-map": {"cascades": key, "reuse_depth": False}} if key != "none" else None
                start = time.perf_counter()
                renderer.render(scene, view, technique="shadow-map" if key != "none" else "none", settings=settings)
                if rep:  # the first round warms up
                    runs[key].append(time.perf_counter() - start)
        print({k: f"{1000 * float(np.median(v)):.0f} ms" for k, v in runs.items()})
    finally:
        renderer.free()


if __name__ == "__main__":
    main()
