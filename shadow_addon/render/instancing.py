"""GPU instancing in plain numpy: many objects of one mesh become one instanced object.

Geometry-nodes instances (and any copies of one mesh) arrive as separate :class:`SceneObject` s that share
one :class:`TriMesh`.  :func:`group_instances` turns each set of at least :data:`MIN_INSTANCES` objects with
the same mesh content (``mesh.key``), the same materials, colour and flags and the same handedness (sign of
the matrix's determinant: one front-face rule per draw) into one object whose ``instances`` hold every
object -> world matrix; the G-buffer and the shadow-map depth pass then draw it once per pass with the
matrices read by ``gl_InstanceID`` from a matrix texture, only the instances that the pass's frustum can
hold (both in :mod:`shadow_addon.core.instances`); shadow volumes plan all instances at once
(:mod:`shadow_addon.passes.shadow_volume.instanced`).  Code that works per placement (the transparency pass,
all-edges shadow volumes) expands them again (:func:`~shadow_addon.core.instances.expand_instances`).

Not grouped: the floor, blended materials (the transparency pass sorts objects back to front) and
casters with cut-out shadows (their depth draw is per material): they stay one object each.
Nothing here imports Blender or the GPU.
"""

from __future__ import annotations

import dataclasses
import operator

import numpy as np

from ..core.instances import affine, expand_instances, matrix_texels, visible  # noqa: F401  (the passes' side)
from ..core.memo import ObjectMemo, object_state, same_state

MIN_INSTANCES = 8
"""Fewest objects of one mesh (same materials and flags) that become one instanced object (fewer: drawn one
by one, as before).  ``group_instances(scene, min_count=...)`` overrides it (tests draw both ways)."""


def _group_key(o) -> tuple | None:
    """What objects must share to be drawn as instances of one another (None: never grouped)."""
    if o.instances is not None or o.is_floor or o.blended or o.shadow_cutout:
        return None
    return (
        o.mesh.key,
        tuple(id(m) for m in o.materials),
        o.color.tobytes(),
        float(o.checker),
        tuple(map(tuple, o.checker_colors)),
        bool(o.holdout),
    )


def group_instances(scene, min_count: int | None = None, keys: list | None = None):
    """The scene with every set of at least ``min_count`` (default :data:`MIN_INSTANCES`) interchangeable
    objects (same mesh content, materials, colour, flags and handedness; affine matrices) replaced by one
    instanced object at the place of the first of them; the scene itself when nothing groups.  ``min_count``
    0 groups nothing; ``keys``: each object's :func:`_group_key` when the caller keeps them."""
    n_min = MIN_INSTANCES if min_count is None else int(min_count)
    objs = scene.objects
    if n_min <= 0 or len(objs) < n_min:
        return scene
    keys = [_group_key(o) for o in objs] if keys is None else keys
    counts: dict = {}
    for k in keys:
        if k is not None:
            counts[k] = counts.get(k, 0) + 1
    if not any(c >= n_min for c in counts.values()):
        return scene
    cand = [i for i, k in enumerate(keys) if k is not None and counts[k] >= n_min]
    mats = np.stack([objs[i].matrix for i in cand])
    keep = affine(mats)  # (the matrix texture holds affine matrices; Blender's always are)
    cand, mats = [i for i, k in zip(cand, keep) if k], mats[keep]
    if not cand:
        return scene
    flip = np.linalg.det(mats[:, :3, :3]) < 0.0
    groups: dict = {}
    for j, i in enumerate(cand):
        groups.setdefault((keys[i], bool(flip[j])), []).append(j)
    first = {}  # object index -> the instanced object that takes its place
    members = set()
    for rows in groups.values():
        idx = [cand[j] for j in rows]
        if len(rows) < n_min:
            continue
        members.update(idx)
        lead = objs[idx[0]]
        first[idx[0]] = dataclasses.replace(
            lead, matrix=mats[rows[0]], instances=mats[rows], name=f"{lead.name} (x{len(rows)})"
        )
    if not first:
        return scene
    out = [first[i] if i in first else o for i, o in enumerate(objs) if i in first or i not in members]
    return dataclasses.replace(scene, objects=out)


class InstanceGrouper:
    """:func:`group_instances` with the last answer kept: a scene whose objects are the very objects of the last
    call's, in the same order (an unchanged viewport redraw or an F12 on a kept depsgraph,
    :class:`~shadow_addon.bridge.incremental.KeptScene`), gets the last grouping again without the keys and the
    matrix stacks being made anew (10,000 instances: 40-60 ms of Python a frame), and the same instanced
    objects, so what the passes keep per object still holds.  "The very objects" means the same object with the
    same attribute values (:func:`~shadow_addon.core.memo.object_state`: a matrix, mesh or material assigned
    anew, as a script moving ``obj.matrix = ...`` does, groups again).  A regrouping works out the group key of
    new or changed objects only (an :class:`~shadow_addon.core.memo.ObjectMemo`): a moved one of 2,000 objects
    costs one key, not 2,000.  ``stats``: ``grouped`` / ``reused``."""

    def __init__(self):
        self._objects: list = []
        self._state: list = []  # each object's attribute values when it was grouped (object_state)
        self._key_list: list = []  # each object's _group_key, in the order of _objects
        self._keys = ObjectMemo()  # each object's _group_key
        self._out: list | None = None  # the grouped objects; None: nothing grouped (the scene was returned)
        self._min: int | None = None
        self.stats = {"grouped": 0, "reused": 0}

    def clear(self) -> None:
        self._objects, self._state, self._key_list, self._out, self._min = [], [], [], None, None
        self._keys.clear()

    def __call__(self, scene, min_count: int | None = None):
        objs = scene.objects
        min_count = MIN_INSTANCES if min_count is None else int(min_count)  # (read now: a test may change it)
        state = [object_state(o) for o in objs]
        same = (
            self._min == min_count
            and len(objs) == len(self._objects)
            and len(objs) > 0
            and all(map(operator.is_, objs, self._objects))
            and all(map(same_state, state, self._state))
        )
        if same:
            self.stats["reused"] += 1
            return scene if self._out is None else dataclasses.replace(scene, objects=list(self._out))
        if len(objs) == len(self._objects):  # the same list but for a few: their keys alone are looked up
            keep = list(map(operator.is_, objs, self._objects))
            keys = [
                k if kept and same_state(st, was) else self._keys.get(o, _group_key, st)
                for o, st, was, k, kept in zip(objs, state, self._state, self._key_list, keep)
            ]
        else:
            keys = [self._keys.get(o, _group_key, st) for o, st in zip(objs, state)]  # (a moved one's alone is made)
        self._keys.round()
        out = group_instances(scene, min_count, keys)
        self.stats["grouped"] += 1
        self._objects, self._state, self._key_list, self._min = list(objs), state, keys, min_count
        self._out = None if out is scene else list(out.objects)
        return out
