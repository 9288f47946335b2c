"""core/memo.py: per-object values kept for the very same object holding the same values (no Blender)."""

from __future__ import annotations

import dataclasses

import numpy as np

from shadow_addon.core.memo import ObjectMemo, object_state, same_state
from shadow_addon.core.scene import Material, SceneObject
from shadow_addon.core.synthetic import sphere


def test_a_value_is_kept_for_the_same_object_and_made_again_for_any_change():
    mesh, mat = sphere(2), Material("m", (0.5, 0.5, 0.5))
    objs = [SceneObject(mesh, np.eye(4), materials=[mat], name=f"o{i}") for i in range(4)]
    memo, calls = ObjectMemo(), []

    def make(o):
        calls.append(o.name)
        return o.name + "!"

    assert [memo.get(o, make) for o in objs] == ["o0!", "o1!", "o2!", "o3!"]
    memo.round()
    assert [memo.get(o, make) for o in objs] == ["o0!", "o1!", "o2!", "o3!"] and len(calls) == 4
    memo.round()
    moved = dataclasses.replace(objs[1], matrix=np.diag([1.0, 1.0, 2.0, 1.0]))  # a new object (KeptScene)
    objs[2].matrix = np.eye(4) * 1.0  # the same object, a matrix assigned anew (a script)
    mat.color = np.array([1.0, 0.0, 0.0])  # a material's value assigned anew: every object of it
    for o in (objs[0], moved, objs[2], objs[3]):
        memo.get(o, make)
    assert calls[4:] == ["o0", "o1", "o2", "o3"] and memo.stats == {"made": 8, "kept": 4}
    memo.round()
    memo.get(objs[3], make)
    assert memo.stats["kept"] == 5
    # an object not asked for over a whole round is dropped
    memo.round()
    memo.round()
    memo.get(objs[3], make)
    assert memo.stats["made"] == 9


def test_same_state_compares_by_identity_into_materials():
    mat = Material("m", (0.5, 0.5, 0.5))
    obj = SceneObject(sphere(1), np.eye(4), materials=[mat, None])
    a = object_state(obj)
    assert same_state(a, object_state(obj)) and len(a) == len(vars(obj)) + len(vars(mat)) + 1
    mat.alpha = 0.5
    assert not same_state(a, object_state(obj))
    assert not same_state(a, a[:-1])
