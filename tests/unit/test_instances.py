"""Instanced objects in numpy: grouping copies of one mesh, culling, the matrix texture (no Blender)."""

from __future__ import annotations

import numpy as np

from shadow_addon.core.instances import (
    INSTANCES_PER_ROW,
    affine,
    expand_instances,
    matrix_texels,
    outward_closed,
    placed_around,
    visible,
)
from shadow_addon.core.mesh import floor_mesh
from shadow_addon.core.scene import CameraSpec, Scene, SceneObject
from shadow_addon.core.synthetic import sphere
from shadow_addon.core.view import look_at
from shadow_addon.render.instancing import InstanceGrouper, group_instances


def _moved(x, y=0.0, mirror=False):
    m = np.eye(4)
    m[:3, 3] = (x, y, 0.5)
    if mirror:
        m[0, 0] = -1.0
    return m


def _scene(n=10, mirrored=3):
    mesh = sphere(4)
    objs = [SceneObject(mesh, _moved(i), name=f"s{i}") for i in range(n)]
    objs += [SceneObject(mesh, _moved(i, 5.0, mirror=True), name=f"m{i}") for i in range(mirrored)]
    objs.append(SceneObject(floor_mesh(40.0), np.eye(4), checker=0.5))
    objs.append(SceneObject(mesh, _moved(0, -5.0), color=(1.0, 0.0, 0.0), name="red"))
    return Scene(objs, [], CameraSpec(look_at(np.array([0.0, -20.0, 5.0]), np.zeros(3))))


def test_copies_of_one_mesh_become_one_instanced_object():
    scene = _scene()
    grouped = group_instances(scene, min_count=3)
    inst = [o for o in grouped.objects if o.instances is not None]
    # the plain copies and the mirrored ones group apart (one front-face rule per draw); floor, red stay
    assert sorted(o.count for o in inst) == [3, 10]
    assert len(grouped.objects) == 4 and sum(o.count for o in grouped.objects) == len(scene.objects)
    plain = next(o for o in inst if o.count == 10)
    np.testing.assert_array_equal(plain.instances, np.stack([o.matrix for o in scene.objects[:10]]))
    np.testing.assert_array_equal(plain.matrix, plain.instances[0])
    assert grouped.objects[0] is plain  # at the place of the first of them
    # too few, or grouping off: the scene itself
    assert group_instances(scene, min_count=20) is scene and group_instances(scene, min_count=0) is scene
    # expanding gives back every placement
    back = expand_instances(grouped)
    assert sorted(o.matrix.tobytes() for o in back.objects) == sorted(o.matrix.tobytes() for o in scene.objects)
    assert all(o.instances is None for o in back.objects)


def test_the_grouper_gives_the_same_instanced_objects_for_the_same_objects_and_regroups_a_change():
    import dataclasses

    scene = _scene()
    grouper = InstanceGrouper()
    first = grouper(scene, min_count=3)
    again = grouper(dataclasses.replace(scene, objects=list(scene.objects)), min_count=3)
    assert grouper.stats == {"grouped": 1, "reused": 1}
    assert again.objects is not first.objects and all(a is b for a, b in zip(again.objects, first.objects))
    assert len(again.objects) == len(first.objects)
    # one copy moved (a new object, as KeptScene makes it): grouped anew, the moved matrix in the instances
    objs = list(scene.objects)
    objs[2] = dataclasses.replace(objs[2], matrix=_moved(2, 9.0))
    made = grouper._keys.stats["made"]
    moved = grouper(dataclasses.replace(scene, objects=objs), min_count=3)
    assert grouper.stats["grouped"] == 2
    assert grouper._keys.stats["made"] == made + 1  # the moved copy's group key alone was worked out again
    assert moved.objects[0] is not first.objects[0] and moved.objects[0].instances[2][1, 3] == 9.0
    # another min_count, or a scene that groups nothing, is not taken for the last one
    assert grouper(scene, min_count=20) is scene and grouper.stats["grouped"] == 3
    assert grouper(scene, min_count=20) is scene and grouper.stats["reused"] == 2
    # the same object with a matrix assigned anew (a script's ``obj.matrix = ...``) is grouped anew too
    grouper(scene, min_count=3)
    scene.objects[4].matrix = _moved(4, -7.0)
    again = grouper(scene, min_count=3)
    assert grouper.stats == {"grouped": 5, "reused": 2} and again.objects[0].instances[4][1, 3] == -7.0


def test_world_positions_and_placements_cover_every_instance():
    grouped = group_instances(_scene(), min_count=3)
    plain = grouped.objects[0]
    v = len(plain.mesh.positions)
    w = plain.world_positions()
    assert w.shape == (10 * v, 3)
    np.testing.assert_allclose(w[3 * v : 4 * v], plain.instance(3).world_positions())
    assert plain.placements().shape == (10, 4, 4) and grouped.objects[1].placements().shape[0] in (1, 3)


def test_culling_keeps_the_instances_a_frustum_can_hold():
    grouped = group_instances(_scene(), min_count=3)
    plain = grouped.objects[0]
    # an orthographic box around x in [-1.5, 3.5]: spheres (radius 1) at x = 0..4 touch it, 5..9 do not
    vp = np.diag([1 / 2.5, 1 / 10.0, 1 / 10.0, 1.0])
    vp[0, 3] = -1.0 / 2.5
    np.testing.assert_array_equal(visible(plain, vp), np.arange(5))
    assert [o.matrix[0, 3] for o in placed_around(plain, (-0.5, 0.0, 0.5))] == [0.0]


def test_the_matrix_texture_holds_each_model_matrix_s_first_three_rows():
    rng = np.random.default_rng(3)
    m = np.tile(np.eye(4), (INSTANCES_PER_ROW + 3, 1, 1))
    m[:, :3, :4] = rng.normal(size=(len(m), 3, 4))
    texels = matrix_texels(m)
    assert texels.shape == (2, INSTANCES_PER_ROW * 3, 4) and texels.dtype == np.float32
    i = INSTANCES_PER_ROW + 1  # the second row's second instance
    np.testing.assert_allclose(texels[1, 3:6], m[i, :3], rtol=1e-6)
    assert affine(m).all() and not affine(m * 2.0).any()


def test_outward_closed_needs_a_closed_consistent_outward_winding():
    """What lets the G-buffer cull back faces: a closed mesh wound consistently, facing out."""
    from shadow_addon.core.mesh import TriMesh

    ball = sphere(8)
    assert outward_closed(ball)
    inside_out = TriMesh(ball.positions, ball.triangles[:, ::-1])
    assert inside_out.report.closed and not outward_closed(inside_out)
    flipped = ball.triangles.copy()
    flipped[5] = flipped[5, ::-1]  # one triangle turned: still closed, no longer consistent
    one_flipped = TriMesh(ball.positions, flipped)
    assert one_flipped.report.closed and not outward_closed(one_flipped)
    assert not outward_closed(TriMesh(ball.positions, ball.triangles[1:]))  # open
