"""Which faces a shadow-map depth pass may cull (plain numpy): hole caps and the tests around them.

A depth pass that culls the faces turned away from a light stores the same depths as one that
draws them all when every ray from the light first meets a face turned towards it.  That holds
for a closed, outward-wound mesh seen from outside; a mesh with holes is closed by *caps*
(:func:`hole_caps`), and the technique draws the caps that face the light against the culled map
(:func:`caps_facing`): where one shows, the map is drawn again with every face.
"""

from __future__ import annotations

import numpy as np

from .slots import box_corners


def _ear_clip(pts: np.ndarray) -> list | None:
    """Triangles ``(i, j, k)`` of a simple polygon ``(N, 2)`` (either winding, kept), or ``None``."""
    n = len(pts)
    area = 0.5 * float(np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1]))
    if n < 3 or area == 0.0:
        return None
    sign = 1.0 if area > 0.0 else -1.0

    def turn(o, a, b):
        return sign * (
            (pts[a, 0] - pts[o, 0]) * (pts[b, 1] - pts[o, 1]) - (pts[a, 1] - pts[o, 1]) * (pts[b, 0] - pts[o, 0])
        )

    ring = list(range(n))
    tris = []
    while len(ring) > 3:
        m = len(ring)
        for k in range(m):
            i, j, l = ring[k - 1], ring[k], ring[(k + 1) % m]
            if turn(i, j, l) <= 0.0:
                continue  # a reflex (or straight) corner is no ear
            if any(
                turn(i, j, q) >= 0.0 and turn(j, l, q) >= 0.0 and turn(l, i, q) >= 0.0
                for q in ring
                if q not in (i, j, l)
            ):
                continue  # another corner inside it
            tris.append((i, j, l))
            del ring[k]
            break
        else:
            return None  # no ear: the polygon is not simple
    tris.append(tuple(ring))
    return tris


EAR_CLIP_BUDGET = 200_000
"""Most work the ear-clipping fallback may do for one mesh, counted as the sum of its clipped loops'
squared lengths (ear clipping is about quadratic: 1,000 vertices took 2.2 s; this is about 0.5 s)."""


def _boundary_loops(mesh, tris: np.ndarray) -> list | None:
    """The mesh's hole boundaries as vertex loops walking each hole's edges the other way (as a cap
    that closes the hole is wound), ``[]`` when closed; ``None`` when the back faces can never be
    culled: a directed edge twice (mixed winding, an edge with more than two faces), two holes
    touching at a vertex, or a boundary that is not made of loops."""
    n = int(mesh.positions.shape[0])
    a = tris.reshape(-1)
    b = tris[:, [1, 2, 0]].reshape(-1)
    keys = a * n + b
    if len(np.unique(keys)) != len(keys):  # a directed edge twice: mixed winding or a non-manifold edge
        return None
    open_ = ~np.isin(b * n + a, keys)
    starts, ends = a[open_], b[open_]
    if len(np.unique(starts)) != len(starts):  # two holes touching at a vertex
        return None
    following = dict(zip(starts.tolist(), ends.tolist()))
    loops, seen = [], set()
    for v0 in starts.tolist():
        if v0 in seen:
            continue
        loop, v = [v0], following[v0]
        seen.add(v0)
        while v != v0:
            if v in seen or v not in following:
                return None
            loop.append(v)
            seen.add(v)
            v = following[v]
        loops.append(np.array(loop[::-1], np.int64))  # a cap walks the hole's edges the other way
    return loops


def _loop_plane(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(origin, (u, v), normal)`` of a loop's best-fitting plane (Newell's normal), ``None`` if degenerate."""
    normal = np.cross(pts, np.roll(pts, -1, axis=0)).sum(axis=0)  # Newell: the loop's plane
    length = float(np.linalg.norm(normal))
    if not length > 0.0:
        return None
    normal = normal / length
    u = np.cross(normal, (1.0, 0.0, 0.0) if abs(normal[0]) < 0.9 else (0.0, 1.0, 0.0))
    u /= np.linalg.norm(u)
    return pts[0], np.stack([u, np.cross(normal, u)]), normal


def star_fan(flat: np.ndarray) -> np.ndarray | None:
    """The area centroid of a polygon ``(N, 2)`` when the fan of triangles from it to each edge
    triangulates the polygon (the polygon is star-shaped from its centroid: every fan triangle turns
    the polygon's way, and they go round once), else ``None``.  O(N), in numpy."""
    nxt = np.roll(flat, -1, axis=0)
    cross = flat[:, 0] * nxt[:, 1] - nxt[:, 0] * flat[:, 1]
    area = 0.5 * float(cross.sum())
    if len(flat) < 3 or not abs(area) > 0.0:
        return None
    centre = ((flat + nxt) * cross[:, None]).sum(axis=0) / (6.0 * area)
    p, q = flat - centre, nxt - centre
    turn = np.sign(area) * (p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0])
    if not np.all(turn > 0.0):
        return None
    angle = float(np.arctan2(turn, np.einsum("ij,ij->i", p, q)).sum())
    return centre if abs(angle - 2.0 * np.pi) < np.pi else None  # once round, not twice


def _cap_loop(pts: np.ndarray, ear_budget: list) -> np.ndarray | None:
    """Triangles ``(K, 3, 3)`` closing one loop (wound as the loop), or ``None`` (no simple cap found):
    the fan from the loop's centroid where it is star-shaped (:func:`star_fan`), else ear clipping
    while ``ear_budget[0]`` (the squared lengths left) lasts."""
    plane = _loop_plane(pts)
    if plane is None:
        return None
    origin, axes, normal = plane
    flat = (pts - origin) @ axes.T
    centre = star_fan(flat)
    if centre is not None:
        lift = float(np.mean((pts - origin) @ normal))
        c = origin + centre @ axes + lift * normal
        return np.stack([np.broadcast_to(c, pts.shape), pts, np.roll(pts, -1, axis=0)], axis=1)
    ear_budget[0] -= len(pts) ** 2
    if ear_budget[0] < 0:
        return None
    fan = _ear_clip(flat)
    return None if fan is None else pts[np.array(fan, np.int64).reshape(-1, 3)]


def hole_caps(mesh) -> np.ndarray | None:
    """Triangles that close a mesh's holes, ``(K, 3, 3)`` in mesh coordinates, wound like the mesh;
    ``None`` when the mesh's back faces are never culled (mixed winding, an edge with more than two
    faces, holes that are not simple loops or have no simple cap in their own plane, or faces
    pointing inwards).  A closed mesh has no caps (``K = 0``).

    Each boundary loop is capped in its best-fitting plane, walking its edges the other way, so that
    the mesh and its caps form one closed surface wound one way: by the fan from the loop's centroid
    where the loop is star-shaped from it (O(n): every convex hole, and most others), else by ear
    clipping within :data:`EAR_CLIP_BUDGET` (a long hole of another shape gets no cap: the mesh is
    never culled, which only costs depth-pass time).  Seen from a light outside that surface, the
    first surface along a ray faces the light; it is one of the mesh's own faces unless the ray
    enters through a cap facing the light.  So a depth pass that culls the faces turned away from
    the light stores the same depths as one that draws them all, as long as no cap facing the light
    is nearer than what it stored: the technique draws those caps against the map to check
    (:func:`.draw.caps_show`), and draws the map again with every face when one shows."""
    tris = np.asarray(mesh.triangles, dtype=np.int64)
    if len(tris) == 0:
        return None
    loops = _boundary_loops(mesh, tris)
    if loops is None:
        return None
    positions = np.asarray(mesh.positions, np.float64)
    caps, budget = [np.zeros((0, 3, 3))], [EAR_CLIP_BUDGET]
    for loop in loops:
        cap = _cap_loop(positions[loop], budget)
        if cap is None:
            return None
        caps.append(cap)
    caps = np.concatenate(caps)
    p = np.concatenate([positions[tris], caps])
    volume = float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum()) / 6.0
    if not volume > 0.0:
        return None
    return caps


def merged_caps(members, caps_of) -> np.ndarray | None:
    """:func:`hole_caps` of a merged bucket from its members' (``members``: ``(mesh, matrix)`` pairs in bucket
    order, as :func:`~shadow_addon.render.merge.bake` placed them; ``caps_of(mesh)``: the cached caps of one): each
    member's caps placed by its matrix (corners 1 and 2 swapped for a mirroring one, as the bake swaps its
    triangles), None when any member's back faces can never be culled.  The members share no vertex, so every
    test :func:`hole_caps` makes of the bucket holds of it when it holds of each member (a cap of a moved member
    is its own caps moved), and a moved member costs a matrix product, not the bucket's edges again."""
    placed = [np.zeros((0, 3, 3))]
    for mesh, matrix in members:
        caps = caps_of(mesh)
        if caps is None:
            return None
        if len(caps) == 0:
            continue
        m = np.asarray(matrix, np.float64)
        w = np.einsum("ij,kcj->kci", m[:3, :3], caps) + m[:3, 3]
        if np.linalg.det(m[:3, :3]) < 0.0:
            w = w[:, [0, 2, 1]]
        placed.append(w)
    return np.concatenate(placed)


def outside_bounds(light, obj) -> bool:
    """Whether a light lies outside the world box around an object's mesh box (then outside the mesh)."""
    if light.type == "sun":
        return True
    lo, hi = obj.mesh.bounds  # kept on the mesh: 2M triangles, 0.05 s of reductions each frame
    m = obj.placements()  # an instanced object: outside every instance's box
    w = np.einsum("nij,kj->nki", m[:, :3, :3], box_corners(lo, hi)) + m[:, None, :3, 3]
    lo, hi = w.min(axis=1), w.max(axis=1)
    pad = 1e-6 * np.maximum(np.max(hi - lo, axis=1), 1e-12)[:, None]
    return not np.any(np.all(light.position > lo - pad, axis=1) & np.all(light.position < hi + pad, axis=1))


def caps_facing(light, obj, caps: np.ndarray) -> np.ndarray:
    """The caps of ``obj`` (world coordinates, ``(K, 3, 3)``) that face ``light``."""
    m = obj.placements()  # an instanced object: every instance's caps (one handedness for all)
    w = (np.einsum("nij,kcj->nkci", m[:, :3, :3], caps) + m[:, None, None, :3, 3]).reshape(-1, 3, 3)
    normal = np.cross(w[:, 1] - w[:, 0], w[:, 2] - w[:, 0])
    if np.linalg.det(m[0, :3, :3]) < 0.0:  # a mirroring matrix turns the winding, not the outside
        normal = -normal
    to_light = -np.asarray(light.direction)[None, :] if light.type == "sun" else light.position - w[:, 0]
    return w[np.einsum("ij,ij->i", normal, to_light) >= 0.0]


def face_culling(lights, casters: list, settings: dict, caps_of) -> list:
    """Per light, per caster: the depth pass's face culling, ``FRONT`` (``cull_front`` on a closed
    mesh), ``BACK`` where that stores the same depths (``depth_culling``, a mesh with caps and a light
    outside its box: see :func:`hole_caps`), else ``NONE``.  ``caps_of(mesh)`` is :func:`hole_caps`
    (cached by the technique)."""
    culling = []
    for light, objs in zip(lights, casters):
        modes = []
        for o in objs:
            if settings["cull_front"] and not o.is_floor and o.mesh.report.closed:
                modes.append("FRONT")
            elif settings["depth_culling"] and not o.is_floor and caps_of(o.mesh) is not None:
                modes.append("BACK" if outside_bounds(light, o) else "NONE")
            else:
                modes.append("NONE")
        culling.append(modes)
    return culling


def cap_texels(caps: np.ndarray, slot, size: int) -> tuple[int, int, int, int] | None:
    """The texels ``(x, y, width, height)`` of a ``size``-texel layer that the world triangles
    ``caps`` can cover in ``slot`` (the whole layer when one is behind a perspective slot's eye),
    ``None`` when they cover none: what the hole check reads back."""
    clip = np.c_[caps.reshape(-1, 3), np.ones(caps.size // 3)] @ slot.lookup_matrix(size).T
    x0, y0, x1, y1 = 0, 0, size, size
    if np.all(clip[:, 3] > 0.0):
        t = (clip[:, :2] / clip[:, 3:4] * 0.5 + 0.5) * size
        x0, y0 = np.clip(np.floor(t.min(axis=0)).astype(int) - 1, 0, size)
        x1, y1 = np.clip(np.ceil(t.max(axis=0)).astype(int) + 1, 0, size)
    if x1 <= x0 or y1 <= y0:
        return None
    return int(x0), int(y0), int(x1 - x0), int(y1 - y0)
