"""Instanced objects in plain numpy (``SceneObject.instances``): what every pass needs to honour them.

Culling of instances against a frustum (:func:`visible`), the matrix texture the instanced vertex stages
read by ``gl_InstanceID`` (:func:`matrix_texels`), and :func:`expand_instances` for code that works per
placement.  The grouping itself is :mod:`shadow_addon.render.instancing`.  No Blender, no GPU.
"""

from __future__ import annotations

import dataclasses

import numpy as np

INSTANCES_PER_ROW = 512
"""Instances per row of the matrix texture (:data:`TEXELS_PER_INSTANCE` texels each: 1536 texels wide)."""
TEXELS_PER_INSTANCE = 3
"""RGBA32F texels per instance: the model matrix's first three rows (an instance's matrix is affine: the last row
is 0 0 0 1).  The vertex stage derives the normal matrix from them: on llvmpipe every texel fetched per vertex
counts (7 fetches to 3 halved an instanced G-buffer's time: 10,000 spheres, 4.6 s to 2.4-2.9 s)."""


def expand_instances(scene):
    """The scene with every instanced object replaced by one object per instance (the scene itself when it
    has none): for code that works per placement."""
    if all(o.instances is None for o in scene.objects):
        return scene
    out = []
    for o in scene.objects:
        out.extend([o] if o.instances is None else [o.instance(i) for i in range(o.count)])
    return dataclasses.replace(scene, objects=out)


_CORNER_PICK = np.array([[(i >> 2) & 1, (i >> 1) & 1, i & 1] for i in range(8)], bool)


def box_corners(lo, hi) -> np.ndarray:
    """The 8 corners ``(..., 8, 3)`` of axis-aligned boxes from ``lo`` to ``hi`` (``(..., 3)`` each; one box:
    ``(8, 3)``), x slowest and z fastest: ``lo``, then ``(lo.x, lo.y, hi.z)``, ... ``hi``."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    return np.where(_CORNER_PICK, hi[..., None, :], lo[..., None, :])


def instance_boxes(obj) -> np.ndarray:
    """The world corners ``(count, 8, 3)`` of the mesh's bounding box under each placement."""
    corners = box_corners(*obj.mesh.bounds)
    m = obj.placements()
    return np.einsum("nij,kj->nki", m[:, :3, :3], corners) + m[:, None, :3, 3]


def outside(corners: np.ndarray, view_proj: np.ndarray) -> np.ndarray:
    """Per box of ``corners`` ``(N, 8, 3)`` (world), whether the clip volume of ``view_proj`` (world -> clip) cannot
    hold it: all its 8 corners are beyond one of the six clip planes."""
    clip = np.einsum("ij,nkj->nki", view_proj[:, :3], corners) + view_proj[:, 3]
    x, y, z, cw = clip[..., 0], clip[..., 1], clip[..., 2], clip[..., 3]
    out = np.zeros(len(corners), bool)
    for side in (x > cw, x < -cw, y > cw, y < -cw, z > cw, z < -cw):
        out |= side.all(axis=1)
    return out


def visible(obj, view_proj: np.ndarray) -> np.ndarray:
    """Indices of the placements whose bounding box can touch the clip volume of ``view_proj`` (world ->
    clip): a box is left out only when all its 8 corners are beyond one of the six clip planes."""
    return np.flatnonzero(~outside(instance_boxes(obj), view_proj))


def matrix_texels(m: np.ndarray) -> np.ndarray:
    """The matrix texture's texels ``(rows, INSTANCES_PER_ROW * 3, 4)`` float32 for the affine matrices ``m``
    (N, 4, 4): instance i at row ``i // INSTANCES_PER_ROW``, texels ``3 * (i % INSTANCES_PER_ROW)`` on: the model
    matrix's rows 0..2."""
    n = len(m)
    rows = max(1, -(-n // INSTANCES_PER_ROW))
    out = np.zeros((rows * INSTANCES_PER_ROW, TEXELS_PER_INSTANCE, 4), np.float32)
    out[:n] = m[:, :3, :]
    return out.reshape(rows, INSTANCES_PER_ROW * TEXELS_PER_INSTANCE, 4)


def affine(m: np.ndarray) -> np.ndarray:
    """Per matrix of ``m`` (N, 4, 4), whether its last row is 0 0 0 1 (what the matrix texture can hold)."""
    return np.all(m[:, 3] == (0.0, 0.0, 0.0, 1.0), axis=1)


def placed_around(obj, point, pad: float = 0.0) -> list:
    """``[obj]`` for an object with one placement; for an instanced one, each instance whose box (grown by
    ``pad`` on every side) holds ``point``, as an object of its own (:meth:`SceneObject.instance`): what
    per-placement tests of a point (the camera inside a closed mesh) need to look at."""
    if obj.instances is None:
        return [obj]
    w = instance_boxes(obj)
    p = np.asarray(point, np.float64)
    inside = np.all(p > w.min(axis=1) - pad, axis=1) & np.all(p < w.max(axis=1) + pad, axis=1)
    return [obj.instance(int(i)) for i in np.flatnonzero(inside)]


def outward_closed(mesh) -> bool:
    """Whether the mesh is closed, every edge's two triangles wind it in opposite directions (consistently
    oriented) and its signed volume is positive (the windings face out): then, seen from outside, its back faces
    are hidden behind its front faces and need not be drawn.  A closed mesh with a flipped triangle, or turned
    inside out, is not (culling its back faces would open holes or show its inside)."""
    if not mesh.report.closed or len(mesh.triangles) == 0:
        return False
    t = np.asarray(mesh.triangles, np.int64)
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    n = int(t.max()) + 1
    codes = np.sort(directed[:, 0] * n + directed[:, 1])
    if np.any(codes[1:] == codes[:-1]):  # an edge run twice the same way: two triangles disagree
        return False
    p = np.asarray(mesh.positions, np.float64)[t]
    volume = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum()
    return bool(volume > 0.0)


WORLD_BOXES = 16384
"""Most world boxes kept per mesh (:func:`world_box`): one per placement of it, so 10,000 objects sharing a mesh are
bounded once, not each frame."""
KEEP_ROUNDS = 4
"""A kept box not asked for in this many rounds (:func:`next_round`: each ``Scene.world_bounds``) is dropped when its
mesh's memo grows by another 64: a moving object's old placements do not pile up over a long session."""
_ROUND = [0]


def next_round() -> None:
    """A new round of bounds (``Scene.world_bounds`` calls it): boxes asked for from now on count as recent."""
    _ROUND[0] += 1


def world_box(obj, exact: bool = True):
    """``(lo, hi)`` of ``obj.world_positions()`` (None without vertices), kept on the mesh per placements (a mesh is
    read once and placed again each frame; 2M vertices: 0.08 s of reductions).  ``exact`` False: the bounds of
    the mesh's box under each placement (:func:`instance_boxes`): never smaller, no vertex touched."""
    if len(obj.mesh.positions) == 0:
        return None
    if not exact:
        w = instance_boxes(obj)
        return w.min(axis=(0, 1)), w.max(axis=(0, 1))
    key = obj.placements().tobytes()
    memo = obj.mesh.__dict__.setdefault("_world_boxes", {})
    entry = memo.get(key)
    if entry is None:
        p = obj.world_positions()
        entry = memo[key] = [(p.min(axis=0), p.max(axis=0)), _ROUND[0]]
        if len(memo) % 64 == 0 or len(memo) > WORLD_BOXES:
            for k in [k for k, e in memo.items() if e[1] < _ROUND[0] - KEEP_ROUNDS]:
                del memo[k]
            while len(memo) > WORLD_BOXES:
                del memo[next(iter(memo))]
    entry[1] = _ROUND[0]
    return entry[0]
