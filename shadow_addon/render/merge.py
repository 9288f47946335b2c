"""Batched merges of static geometry: many small opaque objects become a few world-space meshes.

Every pass loops over ``scene.objects`` in Python (one G-buffer draw per object and material, per-object
support points, caps, face culling, chunk ranges and depth draws per shadow-map slot, per-object
silhouettes): 2,000 ico spheres of 80 triangles cost seconds a frame in that Python, not on the GPU.
:func:`merge_scene` turns such a scene into one whose small objects are baked into world space and
concatenated into *buckets* of up to :data:`BUCKET_TRIANGLES` triangles, so each pass sees a handful of
objects.  :meth:`~shadow_addon.render.renderer.Renderer.render` calls it once, before the G-buffer.

What is merged, and with what (the *class* of an object, :func:`merge_class`): opaque objects whose every
material is a plain colour (their albedo goes into per-corner colours, :attr:`TriMesh.corner_colors`,
emission into one merged material per emitted radiance), holdouts only with holdouts, closed meshes only
with closed ones and open only with open (:attr:`TriMesh.report`: shadow volumes and the shadow map's face
culling depend on it), objects with image textures only with objects whose materials are the same.  Never
merged (passed through untouched): floors (the shadow map fits its slots around them apart), checker
objects (the checker is in the object's own coordinates), blended, clipped or see-through materials (the
transparency pass sorts objects; cut-outs need their own depth draws), instanced objects (``instances``),
objects over :data:`MAX_OBJECT_TRIANGLES` (already one cheap draw each), a class with a single member, and
every object of a scene with fewer than :data:`MIN_OBJECTS` mergeable ones: ordinary scenes render exactly
as before.

Buckets are spatially coherent and stable: the centres of a class's objects are placed on an absolute
power-of-two grid (the smallest aligned cube holding them all), sorted by Morton code, and an octree node
over the budget is split into its children, consecutive small siblings packed together up to the budget.
Moving an object inside its node changes only its own bucket; every other bucket keeps its key, so its
G-buffer batches and the techniques' per-mesh caches (support points, caps, shadow-volume adjacency, all
keyed by ``mesh.key``) are reused.  A bucket is cached in ``Resources`` (kind ``merge_bucket``, counted by
``stats["merge_bucket_built"]``) under a hash of its members' ``mesh.key``, matrix bytes, material keys and
flags, and the merged mesh's ``key`` *is* that hash: nothing rehashes the merged content.
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np

from ..core import spatial
from ..core.memo import ObjectMemo
from ..core.mesh import ManifoldReport, TriMesh
from ..core.scene import Material, SceneObject

ENABLED = True
"""Module switch: False renders every scene unmerged (tests compare both)."""
MIN_OBJECTS = 64
"""A scene with fewer mergeable objects than this is passed through unchanged."""
MAX_OBJECT_TRIANGLES = 4096
"""Objects with more triangles are drawn on their own (their per-object cost is small beside their own)."""
BUCKET_TRIANGLES = 8192
"""Triangle budget of one merged bucket (the shadow map's chunks of 1,024 still cull inside it).  Small, so moving
one object rebuilds little: on 2,000 objects, F12 after a move took 1.27-1.29x the warm F12 with 32,768 and
0.91-1.07x with 8,192 (the hull, caps and silhouettes of a bucket are rebuilt with it); a dozen more draws cost
nothing beside that."""
MORTON_LEVELS = 10
"""Octree levels of the grid the bucketing sorts centres on (10: 1,024 cells per axis, 30-bit codes)."""


# -- pure numpy: bucketing and baking ---------------------------------------------------------------


def morton_codes(cells: np.ndarray, levels: int = MORTON_LEVELS) -> np.ndarray:
    """:func:`~shadow_addon.core.spatial.morton_codes` on the bucketing grid (:data:`MORTON_LEVELS`)."""
    return spatial.morton_codes(cells, levels)


def root_cube(centres: np.ndarray) -> tuple[np.ndarray, float]:
    """``(origin, size)``: the smallest power-of-two cube on the absolute grid of its own size (or that grid
    shifted by half a cube, which holds any set that straddles a boundary of the first) that holds every
    centre.  Absolute, so it stays put while objects move inside it (bucket membership is stable)."""
    lo, hi = centres.min(axis=0), centres.max(axis=0)
    extent = max(float((hi - lo).max()), 1e-6)
    size = float(2.0 ** np.ceil(np.log2(extent)))
    while True:
        for shift in (0.0, 0.5 * size):
            origin = np.floor((lo - shift) / size) * size + shift
            if np.all(hi < origin + size):
                return origin, size
        size *= 2.0


def buckets(centres: np.ndarray, triangles: np.ndarray, budget: int | None = None) -> list[np.ndarray]:
    """Group objects (their world centres ``(N, 3)`` and triangle counts ``(N,)``) into spatially coherent
    buckets of at most ``budget`` triangles (an object over it alone): a list of index arrays, each in
    Morton order, covering every object once.

    An octree node (a run of equal code prefixes) within the budget is one bucket; one over it splits into
    its children, consecutive children within the budget packed together; a cell at the last level still
    over it is cut in Morton order.  ``budget`` defaults to :data:`BUCKET_TRIANGLES`."""
    budget = BUCKET_TRIANGLES if budget is None else int(budget)
    centres = np.asarray(centres, np.float64).reshape(-1, 3)
    triangles = np.asarray(triangles, np.int64).reshape(-1)
    n = len(centres)
    if n == 0:
        return []
    origin, size = root_cube(centres)
    top = (1 << MORTON_LEVELS) - 1
    cells = np.clip(((centres - origin) / size * (top + 1)).astype(np.int64), 0, top)
    code = morton_codes(cells)
    order = np.argsort(code, kind="stable")
    code = code[order]
    cum = np.concatenate([[0], np.cumsum(triangles[order])])
    groups: list[tuple[int, int]] = []

    def cut(a: int, b: int) -> None:  # one cell: runs in order, each within the budget
        start = a
        for i in range(a + 1, b):
            if cum[i + 1] - cum[start] > budget:
                groups.append((start, i))
                start = i
        groups.append((start, b))

    def split(a: int, b: int, level: int) -> None:  # order[a:b] share the top 3 * level bits
        if cum[b] - cum[a] <= budget:
            groups.append((a, b))
            return
        if level == MORTON_LEVELS:
            cut(a, b)
            return
        child = (code[a:b] >> (3 * (MORTON_LEVELS - level - 1))) & 7
        edges = a + np.searchsorted(child, np.arange(9))
        run = None
        for k in range(8):
            ca, cb = int(edges[k]), int(edges[k + 1])
            if ca == cb:
                continue
            if cum[cb] - cum[ca] > budget:
                if run is not None:
                    groups.append(run)
                    run = None
                split(ca, cb, level + 1)
            elif run is not None and cum[cb] - cum[run[0]] <= budget:
                run = (run[0], cb)
            else:
                if run is not None:
                    groups.append(run)
                run = (ca, cb)
        if run is not None:
            groups.append(run)

    split(0, n, 0)
    return [order[a:b] for a, b in groups]


def inverse_transposes(lin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(inverse transposes (N, 3, 3), determinants (N,))`` of ``N`` 3x3 matrices, from cofactors (no
    LAPACK call per matrix: under load its threads cost milliseconds each); a singular one gives zeros."""
    c0, c1, c2 = lin[:, :, 0], lin[:, :, 1], lin[:, :, 2]
    cof = np.stack([np.cross(c1, c2), np.cross(c2, c0), np.cross(c0, c1)], axis=2)  # columns
    det = np.einsum("ij,ij->i", c0, cof[:, :, 0])
    safe = np.where(det != 0.0, det, 1.0)
    return np.where((det != 0.0)[:, None, None], cof / safe[:, None, None], 0.0), det


def bake(parts: list[dict]) -> dict:
    """Concatenate meshes placed by their matrices into one world-space triangle list (vectorised over
    every part's vertices and corners at once).

    Each part: ``positions (V, 3)``, ``triangles (T, 3)``, ``normals (T, 3, 3)`` (local corner normals),
    ``matrix (4, 4)``, ``colors (T, 3, 3)``, ``material_index (T,)`` and optionally ``uvs (T, 3, 2)``.
    Returns the same keys for the merged mesh: positions transformed, normals by the inverse transpose
    (as the G-buffer's vertex stage does, not normalised: the fragment stage normalises the interpolated
    normal, so merged and unmerged shade alike), and the corners of a mirrored part (negative determinant)
    swapped so its outside stays counter-clockwise."""
    n_v = np.array([len(p["positions"]) for p in parts])
    n_t = np.array([len(p["triangles"]) for p in parts])
    m = np.stack([np.asarray(p["matrix"], np.float64) for p in parts])
    lin = m[:, :3, :3]
    inv_t, det = inverse_transposes(lin)
    ti = np.repeat(np.arange(len(parts)), n_t)
    # one matrix product per part (a gathered (V, 3, 3) einsum took 2 ms a bucket of 8,192 triangles)
    positions = np.concatenate(
        [np.asarray(p["positions"], np.float64) @ a.T + b for p, a, b in zip(parts, lin, m[:, :3, 3])]
    )
    offsets = np.concatenate([[0], np.cumsum(n_v)[:-1]])
    triangles = np.concatenate([np.asarray(p["triangles"], np.int64) for p in parts]) + offsets[ti][:, None]
    normals = np.concatenate([np.asarray(p["normals"], np.float64) @ a.T for p, a in zip(parts, inv_t)])
    colors = np.concatenate([np.asarray(p["colors"], np.float32) for p in parts])
    material_index = np.concatenate([np.asarray(p["material_index"], np.int32) for p in parts])
    uvs = None
    if any(p.get("uvs") is not None for p in parts):
        uvs = np.concatenate(
            [
                np.asarray(p["uvs"] if p.get("uvs") is not None else np.zeros((k, 3, 2)), np.float32)
                for p, k in zip(parts, n_t)
            ]
        )
    flip = det[ti] < 0.0  # mirrored: swap corners 1 and 2 of each of its triangles
    if flip.any():
        swap = [0, 2, 1]
        triangles[flip] = triangles[flip][:, swap]
        normals[flip] = normals[flip][:, swap]
        colors[flip] = colors[flip][:, swap]
        if uvs is not None:
            uvs[flip] = uvs[flip][:, swap]
    return {
        "positions": positions,
        "triangles": triangles.astype(np.int32),
        "normals": normals.astype(np.float32),
        "colors": colors,
        "material_index": material_index,
        "uvs": uvs,
    }


# -- objects: what merges with what ------------------------------------------------------------------


def _f(a) -> bytes:
    return np.asarray(a, np.float64).tobytes()


def _plain(mat) -> bool:
    """A material whose albedo is one colour (or the mesh's colours) and whose opacity is 1."""
    return mat.blend == "opaque" and mat.image is None and mat.alpha_image is None


def material_key(mat) -> bytes:
    """What tells two materials apart for merging (their look in every pass)."""
    if mat is None:
        return b"none"
    parts = [_f(mat.color), _f(mat.emission), bytes([mat.vertex_colors]), mat.blend.encode(), _f(mat.alpha)]
    for img in (mat.image, mat.alpha_image):
        parts.append(b"-" if img is None else f"{img.key}/{img.interpolation}".encode())
    return b"|".join(parts)


def mergeable(obj) -> bool:
    """Whether ``obj`` may be merged at all, as far as its kind says (see the module docstring for why each
    kind is not); :func:`merge_scene` also leaves out non-finite matrices and meshes."""
    if getattr(obj, "instances", None) is not None or obj.checker > 0 or obj.is_floor:
        return False
    if not 0 < len(obj.mesh.triangles) <= MAX_OBJECT_TRIANGLES:
        return False
    return not any(m is not None and m.blend != "opaque" for m in obj.materials)


def _mesh_info(mesh) -> tuple:
    """``(closed, finite, local centre)`` of a mesh, cached by :func:`merge_scene` under its key."""
    lo, hi = mesh.bounds
    return bool(mesh.report.closed), bool(np.all(np.isfinite(mesh.positions))), (lo + hi) / 2.0


def merge_class(obj, closed: bool) -> tuple:
    """Objects merge only within one class: holdout or not, closed or open, and for objects with image
    textures the exact materials (plain-colour objects all share one)."""
    plain = all(m is None or _plain(m) for m in obj.materials)
    materials = None if plain else tuple(material_key(m) for m in obj.materials)
    return (bool(obj.holdout), bool(closed), materials)


def _signature(obj) -> bytes:
    """A member's part of its bucket's key: mesh content key, matrix bytes, colour, material keys, flags."""
    return b"|".join(
        [obj.mesh.key.encode(), obj.matrix.tobytes(), _f(obj.color), bytes([obj.holdout])]
        + [material_key(m) for m in obj.materials]
    )


def _corner_colors(obj) -> np.ndarray:
    """Each corner's albedo as the G-buffer composes it for a plain material (``gbuffer.bind_albedo``): the
    mesh's own colours where it has them and there is no material (or one that reads them), else the
    material's colour, else the object's."""
    mesh = obj.mesh
    t = len(mesh.triangles)
    if mesh.corner_colors is not None:
        own = mesh.corner_colors.astype(np.float32)
    elif mesh.colors is not None:
        own = mesh.colors[mesh.triangles].astype(np.float32)
    else:
        own = None
    out = np.empty((t, 3, 3), np.float32)
    for index, tris in mesh.material_groups:
        mat = obj.material(index)
        if own is not None and (mat is None or mat.vertex_colors):
            out[tris] = own[tris]
        else:
            out[tris] = np.asarray(mat.color if mat is not None else obj.color, np.float32)
    return out


def member_parts(members: list, signatures: list | None = None) -> tuple:
    """``(signatures, corners)`` of a bucket's members: each one's :func:`_signature` digest (of ``signatures``
    when given: :func:`merge_scene` has them) and the world corners ``(M, 8, 3)`` of its mesh box under its
    matrix.  A pass that keeps work per region (the shadow map's partial
    redraw) tells from these which members of a rebuilt bucket changed and where they were or are."""
    from ..core.instances import box_corners

    signatures = [_signature(o) for o in members] if signatures is None else signatures
    sigs = tuple(hashlib.blake2b(s, digest_size=16).digest() for s in signatures)
    lo = np.array([o.mesh.bounds[0] for o in members])
    hi = np.array([o.mesh.bounds[1] for o in members])
    m = np.array([o.matrix for o in members])
    return sigs, np.einsum("nij,nkj->nki", m[:, :3, :3], box_corners(lo, hi)) + m[:, None, :3, 3]


def _build_bucket(members: list, key: str, signatures: list | None = None, colors=_corner_colors) -> SceneObject:
    """One merged object from ``members`` (one class, Morton order): a world-space TriMesh whose key is
    ``key``, identity matrix, and a material list: one vertex-colour material per emitted radiance for
    plain materials, the members' own materials (shared: the class says they are the same) otherwise.
    ``signatures``: the members' :func:`_signature`; ``colors(obj)``: its :func:`_corner_colors` (the caller's
    memo: a rebuilt bucket works out only its new members')."""
    materials: list[Material] = []
    slots: dict[bytes, int] = {}
    parts = []
    for obj in members:
        mesh = obj.mesh
        local = np.zeros(max(len(obj.materials), 1) + 1, np.int32)
        for index in range(len(local)):
            mat = obj.material(index)
            if mat is None or _plain(mat):
                emission = np.zeros(3) if mat is None else mat.emission
                skey = b"plain" + _f(emission)
                if skey not in slots:
                    slots[skey] = len(materials)
                    materials.append(Material("merged", np.ones(3), emission=emission.copy(), vertex_colors=True))
            else:
                skey = b"own" + material_key(mat)
                if skey not in slots:
                    slots[skey] = len(materials)
                    materials.append(mat)
            local[index] = slots[skey]
        mi = mesh.material_index if mesh.material_index is not None else np.zeros(len(mesh.triangles), np.int32)
        mi = np.where((mi >= 0) & (mi < len(obj.materials)), mi, len(local) - 1)  # no material: plain colour
        if not obj.materials:
            mi = np.zeros(len(mesh.triangles), np.int32)
        parts.append(
            {
                "positions": mesh.positions,
                "triangles": mesh.triangles,
                "normals": mesh.corner_normals,
                "matrix": obj.matrix,
                "colors": colors(obj),
                "material_index": local[mi],
                "uvs": mesh.uvs,
            }
        )
    baked = bake(parts)
    names = [o.name for o in members]
    shown = ", ".join(names[:3]) + (f", ... {names[-1]}" if len(names) > 3 else "")
    name = f"{len(members)} merged objects ({shown})"
    merged = TriMesh(
        baked["positions"],
        baked["triangles"],
        name=name,
        source={"type": "merged", "objects": names},
        normals=baked["normals"],
        uvs=baked["uvs"],
        material_index=baked["material_index"],
        corner_colors=baked["colors"],
    )
    merged.__dict__["key"] = key  # cached_property: the members' hash, never the content
    merged.__dict__["member_parts"] = member_parts(members, signatures)
    merged.__dict__["members"] = [(o.mesh, o.matrix) for o in members]  # what per-mesh work composes from
    reports = [o.mesh.report for o in members]
    merged.__dict__["report"] = ManifoldReport(  # a disjoint union: the members' counts add up
        *(sum(getattr(r, f.name) for r in reports) for f in dataclasses.fields(ManifoldReport))
    )
    return SceneObject(merged, np.eye(4), materials=materials, name=name, holdout=members[0].holdout)


def _facts(obj, resources) -> tuple | None:
    """What :func:`merge_scene` needs of one object, None when it is not :func:`mergeable`: its class, triangle
    count, mesh centre (mesh coordinates), whether its mesh is finite, and its :func:`_signature`."""
    if not mergeable(obj):
        return None
    closed, finite, centre = resources.cache("merge_mesh", obj.mesh.key, lambda m=obj.mesh: _mesh_info(m))
    return merge_class(obj, closed), len(obj.mesh.triangles), centre, finite, _signature(obj)


def merge_scene(scene, resources, memo: ObjectMemo | None = None):
    """``scene`` with its small static objects merged into cached buckets (see the module docstring), or
    ``scene`` itself when nothing merges.  ``resources`` (:class:`~shadow_addon.core.resources.Resources`)
    keeps each bucket between frames; ``memo`` (the renderer's :class:`~shadow_addon.core.memo.ObjectMemo`)
    keeps each object's :func:`_facts`, so a frame of the same objects (or of all but a moved one) works out
    no signature again: 2,000 objects, about 30 ms of Python a frame."""
    if not ENABLED:
        return scene
    memo = ObjectMemo() if memo is None else memo
    facts = [memo.get(o, lambda o: _facts(o, resources)) for o in scene.objects]
    memo.round()

    def colors(o):
        return memo.extra(o, "corner_colors", _corner_colors)

    candidates = [i for i, f in enumerate(facts) if f is not None]
    if len(candidates) < MIN_OBJECTS:
        return scene
    objs = [scene.objects[i] for i in candidates]
    info = [facts[i] for i in candidates]
    mats = np.stack([o.matrix for o in objs])
    finite = np.isfinite(mats).all(axis=(1, 2)) & np.array([f[3] for f in info])
    centres = np.einsum("nij,nj->ni", mats[:, :3, :3], np.array([f[2] for f in info])) + mats[:, :3, 3]
    classes: dict[tuple, list[int]] = {}
    for k, f in enumerate(info):
        if finite[k]:
            classes.setdefault(f[0], []).append(k)
    merged: set[int] = set()
    out = []
    for members in classes.values():
        if len(members) < 2:
            continue
        members = np.array(members)
        counts = np.array([info[k][1] for k in members])
        for group in buckets(centres[members], counts):
            if len(group) < 2:
                continue
            bucket = [objs[k] for k in members[group]]
            sigs = [info[k][4] for k in members[group]]
            h = hashlib.blake2b(digest_size=16)
            for sig in sigs:
                h.update(sig)
            key = "merged-" + h.hexdigest()

            def build(b=bucket, k=key, s=sigs):
                return _build_bucket(b, k, s, colors)

            out.append(resources.cache("merge_bucket", key, build))
            merged.update(candidates[k] for k in members[group])
    if not merged:
        return scene
    kept = [o for i, o in enumerate(scene.objects) if i not in merged]
    return dataclasses.replace(scene, objects=kept + out)
