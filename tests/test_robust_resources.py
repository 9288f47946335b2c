"""Resources kept across frames by a size-bounded LRU (issue 26, item 9): a render that switches mesh every frame
builds each mesh's batches and shadow-volume adjacency once, not once per switch (the last-frame-only prune built
them 66 times in 200 frames of 7 meshes), and the byte budget still bounds what stays."""

from __future__ import annotations

import pytest
from conftest import load_scene

MESHES = ("dodecahedron", "suzanne", "teapot", "spot", "fandisk", "rocker-arm", "stanford-bunny")
FRAMES = 200


@pytest.fixture(scope="module")
def scenes():
    return [load_scene(f"{name}.obj") for name in MESHES]


@pytest.fixture
def fresh_renderer(gpu_ready):
    from shadow_addon.render.renderer import Renderer

    r = Renderer()
    yield r
    r.free()


def _animate(renderer, scenes, frames=FRAMES):
    for i in range(frames):
        scene = scenes[i % len(scenes)]
        renderer.render(scene, scene.camera.view(32, 24), technique="shadow-volume", read_color=False)


def test_switching_mesh_every_frame_builds_each_mesh_once(fresh_renderer, scenes):
    _animate(fresh_renderer, scenes)
    stats = fresh_renderer.resources.stats
    assert stats["sv_adjacency_built"] == len(MESHES)  # one per mesh (the floor casts too: same key in every scene)
    batches = len({(o.mesh.key, i) for s in scenes for o in s.objects for i, _ in o.mesh.material_groups})
    assert stats["gbuffer_batch_built"] == batches
    assert not any(k.endswith("_freed") for k in stats)
    assert 0 < fresh_renderer.resources.bytes <= fresh_renderer.resources.budget_bytes


def _count(stats, suffix):
    return sum(v for k, v in stats.items() if k.endswith(suffix))


def test_the_budget_evicts_the_least_recently_used(fresh_renderer, scenes):
    res = fresh_renderer.resources
    _animate(fresh_renderer, scenes[:3], frames=3)  # meshes 0, 1, 2 all kept
    res.budget_bytes = res.bytes - 1  # one byte short
    _animate(fresh_renderer, scenes[:1], frames=1)  # mesh 0 touched again: mesh 1 is now the least recent
    assert _count(res.stats, "_freed") >= 1 and res.bytes <= res.budget_bytes
    built = _count(res.stats, "_built")
    _animate(fresh_renderer, [scenes[2], scenes[0]], frames=2)  # still there
    assert _count(res.stats, "_built") == built
    _animate(fresh_renderer, scenes[1:2], frames=1)  # what went of mesh 1 is rebuilt
    assert _count(res.stats, "_built") > built


def test_a_frame_keeps_what_it_drew_even_over_budget(fresh_renderer, scenes):
    res = fresh_renderer.resources
    res.budget_bytes = 1
    _animate(fresh_renderer, scenes[:1], frames=3)
    assert res.stats["sv_adjacency_built"] == 1 and len(res) > 0
    _animate(fresh_renderer, scenes[1:2], frames=1)
    assert res.stats["sv_adjacency_freed"] == 1  # the other mesh's resources went at once
