"""Shadow volumes, the plain-numpy half: what to draw, decided before any GPU call.

Everything here is numpy over plain data (``TriMesh``, 4x4 matrices, ``Light``, ``View``) and
imports nothing of Blender, so it is tested without a GPU (``tests/unit/test_shadow_volume_*.py``):

- the volume pass's matrices: :func:`volume_projection` (far plane at infinity), the light in a
  mesh's raw coordinates (:func:`light_in_object`), objects that cast at all (:func:`invertible`);
- per mesh, once: :class:`MeshShape` (closedness, caster bounds) and :class:`SilhouettePlan`
  (the adjacency of :mod:`.adjacency` laid out for the per-light work);
- per object and light: :func:`light_params` (front-only, edge-on tolerance, winding),
  every face's sign, the silhouette records with their multiplicities and the volume triangles
  grouped by weight (:meth:`SilhouettePlan.volume_triangles`), gathered by :func:`plan_silhouettes`;
- casters out of a light's reach: :func:`out_of_reach` (a spot's cone, an area light's back), :func:`in_reach`;
- the z-pass test: the near-plane rectangle (:func:`near_rectangle`), the hull of it and the
  light (:func:`zpass_hull`), the test of a box against it (:func:`outside_hull`), and the clip
  planes of the receivers' box (:func:`receiver_box_planes`);
- reading the counts back: :func:`debug_image`.

The GPU half (shaders, vertex buffers, the counting passes, the resolve) is :mod:`.shaders` and
:mod:`.counting`; the technique that runs them is :mod:`.technique`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .adjacency import Adjacency

CASTER_MODES = ("auto", "front", "both")
"""``casters``: which triangles cast (see :func:`light_params`)."""
METHODS = ("silhouette", "all-edges")
"""``method``: volumes from silhouettes found here, or every edge instanced on the GPU."""
COUNTINGS = ("auto", "z-fail")
"""``counting`` (silhouette): z-pass where :func:`plan_silhouettes` proves it right, or z-fail always."""
MAX_SAMPLES = 64
"""Most light samples per light (``samples``): each one is a full volume pass."""

COUNT_EPS = 0.5
"""A z-fail count further than this from 0 means shadowed (counts are exact small integers in
float32); the resolve shader and :func:`debug_image` both test it (the shader as a define)."""

FAR_EPSILON = 1e-3
"""The volume projection maps z to (1 - eps) w - (2 - eps) near: points at infinity (w = 0 in
the world) land strictly inside the far plane while the near plane stays where it was."""

PLANE_TOLERANCE = 1e-5
"""A face whose plane passes within this fraction of (light distance + mesh size) of a point
light, or at this angle (radians) to a sun's direction, is edge-on: it casts nothing."""

CLIP_PLANES = 6
"""z-pass volumes are clipped (gl_ClipDistance) to the box around every receiver and the near-plane
rectangle: no segment from the camera to a visible surface leaves it.  The shaders' VolumeBlock
sizes its plane array with it (a define)."""

ZPASS_MARGIN = 1e-4
"""The z-pass test keeps an object's box this many scene radii clear of the hull of the
near-plane rectangle and the light (and grows the rectangle by this share)."""


# -- matrices -----------------------------------------------------------------------------------


def volume_projection(proj: np.ndarray) -> np.ndarray:
    """The view's projection with the far plane at infinity (perspective) or no depth range (ortho).

    Perspective: row 2 becomes ``(1 - eps) * row3 - (2 - eps) * near * e_w``: the near plane
    is unchanged (z >= -w <=> w >= near) and z < w for every point in front, finite or
    not.  Orthographic: z = 0, nothing is clipped in depth; the fragment stage decides
    what is behind the surface.
    """
    p = np.array(proj, dtype=np.float64)
    out = p.copy()
    if abs(p[3, 3]) < 0.5:
        a, b = p[2, 2], p[2, 3]
        near = b / (a - 1.0)
        out[2] = (1.0 - FAR_EPSILON) * p[3]
        out[2, 3] -= (2.0 - FAR_EPSILON) * near
    else:
        out[2] = 0.0
    return out


def invertible(matrix: np.ndarray) -> bool:
    """A finite object matrix with a non-singular linear part (a flattened object casts nothing)."""
    m = np.asarray(matrix, dtype=np.float64)
    if not np.all(np.isfinite(m)):
        return False
    scale = float(np.abs(m[:3, :3]).max())
    return scale > 0.0 and abs(float(np.linalg.det(m[:3, :3]))) > 1e-12 * scale**3


def light_in_object(light, matrix: np.ndarray) -> np.ndarray:
    """Homogeneous light in the mesh's raw coordinates: (position, 1) or (unit direction to the sun, 0)."""
    inv = np.linalg.inv(matrix)
    if light.type == "sun":
        d = inv[:3, :3] @ (-np.asarray(light.direction, dtype=np.float64))
        return np.append(d / max(np.linalg.norm(d), 1e-30), 0.0)
    return inv @ np.append(np.asarray(light.position, dtype=np.float64), 1.0)


# -- the z-pass test ---------------------------------------------------------------------------------


def near_rectangle(view) -> np.ndarray | None:
    """World corners (4, 3) of a perspective view's near-plane rectangle, in order around it; None
    for an orthographic view (its volume pass clips nothing in depth, so z-pass has no start)."""
    if not view.is_perspective:
        return None
    inv = np.linalg.inv(view.proj_matrix @ view.view_matrix)
    ndc = np.array([[-1.0, -1.0, -1.0, 1.0], [1.0, -1.0, -1.0, 1.0], [1.0, 1.0, -1.0, 1.0], [-1.0, 1.0, -1.0, 1.0]])
    h = ndc @ inv.T
    return h[:, :3] / h[:, 3:]


def zpass_hull(quad: np.ndarray, light, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Half-spaces ``n . x <= d`` that each contain the convex hull of the near-plane rectangle
    ``quad`` and the light: a point light's position, or for a sun the rectangle swept towards the
    sun to infinity.  Every point a ray from the rectangle to the light passes lies in that hull.

    Candidates are the hull's faces (the rectangle's plane, one plane through each rectangle edge
    and the light or the sun's direction); a candidate is kept only if every generator of the hull
    lies on its inner side (so degenerate ones, e.g. a light in the near plane, drop out), and is
    moved ``margin`` outwards.  Fewer planes only make the test more conservative.
    """
    centre = quad.mean(axis=0)
    q = centre + (quad - centre) * (1.0 + ZPASS_MARGIN)
    edges = [(q[k], q[(k + 1) % 4]) for k in range(4)]
    if light.type == "sun":
        towards = -np.asarray(light.direction, np.float64)
        normals = [np.cross(b - a, towards) for a, b in edges] + [np.cross(q[1] - q[0], q[3] - q[0])]
        origins = [a for a, _ in edges] + [q[0]]
        points, directions = q, towards[None, :]
    else:
        apex = np.asarray(light.position, np.float64)
        normals = [np.cross(a - apex, b - apex) for a, b in edges] + [np.cross(q[1] - q[0], q[3] - q[0])]
        origins = [apex] * 4 + [q[0]]
        points, directions = np.vstack([q, apex]), np.zeros((0, 3))
    extent = float(np.abs(points - centre).max()) or 1.0
    out_n, out_d = [], []
    for n, o in zip(normals, origins):
        length = float(np.linalg.norm(n))
        if not np.isfinite(length) or length == 0.0:
            continue
        n = n / length
        vals = np.concatenate([(points - o) @ n, (directions @ n) * extent])
        eps = 1e-9 * extent
        if vals.max() > eps:
            if vals.min() < -eps:
                continue  # not a face of the hull
            n = -n
        out_n.append(n)
        out_d.append(float(n @ o) + margin)
    return np.array(out_n).reshape(-1, 3), np.array(out_d)


def outside_hull(hull: tuple[np.ndarray, np.ndarray], corners: np.ndarray) -> bool:
    """True when the points ``corners`` (a box's 8 corners) all lie outside one of the hull's planes."""
    normals, offsets = hull
    if not len(normals):
        return False
    return bool(np.any(np.all(corners @ normals.T > offsets, axis=0)))


def clip_box_planes(lo, hi) -> np.ndarray:
    """(6, 4) homogeneous planes ``p`` with ``p . (x, 1) >= 0`` inside the world box ``lo``-``hi``."""
    planes = np.zeros((CLIP_PLANES, 4))
    for k in range(3):
        planes[2 * k, k], planes[2 * k, 3] = 1.0, -lo[k]
        planes[2 * k + 1, k], planes[2 * k + 1, 3] = -1.0, hi[k]
    return planes


def mesh_bounds(mesh) -> tuple[np.ndarray, np.ndarray] | None:
    """(lo, hi) of a mesh's finite vertices (mesh coordinates); None when it has none."""
    finite = mesh.positions[np.all(np.isfinite(mesh.positions), axis=1)]
    return (finite.min(axis=0), finite.max(axis=0)) if len(finite) else None


def receiver_box_planes(boxes, near_quad: np.ndarray, radius: float, extra=()) -> np.ndarray | None:
    """World clip planes (6, 4) of the box around every object (the floor and non-casters too: all
    that the G-buffer can show) and the near-plane rectangle, grown by ZPASS_MARGIN radii; None when
    a bound is not finite.  ``boxes``: ``(lo, hi, matrix)`` per object (``lo``-``hi`` from
    :func:`mesh_bounds`; objects without finite vertices left out); ``extra``: more world points (M, 3)
    (the box corners of instanced objects)."""
    points = [near_quad] + [box_corners(lo, hi, matrix) for lo, hi, matrix in boxes] + list(extra)
    points = np.vstack(points)
    if not np.all(np.isfinite(points)):
        return None
    margin = ZPASS_MARGIN * radius
    return clip_box_planes(points.min(axis=0) - margin, points.max(axis=0) + margin)


def out_of_reach(light, corners: np.ndarray) -> np.ndarray:
    """(N,) bool: the box of each row of world ``corners`` (N, 8, 3) lies wholly where ``light`` (the real
    light, not a sample of its shape) lights nothing, so nothing in it can darken a point the light lights: it
    casts no volume for the light (nor for any sample of it).

    A spot lights only inside its cone (the composite's smoothstep is 0 at ``cos_outer`` and beyond); a shadow
    ray runs from such a point to a point of the light's sphere (radius ``r``), so it stays inside the cone of the
    same axis and angle whose apex lies ``r / sin(half angle)`` behind the light (it holds the sphere and the
    spot's cone, and is convex): a box whose bounding sphere misses that cone is left out.  An area light lights
    only in front of its plane, and every shadow ray ends on its emitter, in that plane: a box wholly behind the
    plane is left out.  Suns and point lights reach everywhere (nothing is left out)."""
    corners = np.asarray(corners, np.float64)
    n = len(corners)
    if light.type == "area":
        at = (corners - np.asarray(light.position, np.float64)) @ np.asarray(light.direction, np.float64)
        span = np.linalg.norm(corners.max(axis=1) - corners.min(axis=1), axis=1)
        return np.all(at < -1e-6 * np.maximum(span, 1e-12)[:, None], axis=1)
    if light.type != "spot" or n == 0:
        return np.zeros(n, bool)
    half = float(light.spot_angle) / 2.0 + 1e-4  # (a margin against rounding at the cone's surface)
    axis = np.asarray(light.direction, np.float64)
    apex = np.asarray(light.position, np.float64) - axis * (float(light.radius) / np.sin(half))
    centre = corners.mean(axis=1)
    rho = np.linalg.norm(corners - centre[:, None], axis=2).max(axis=1) * (1.0 + 1e-6)
    v = centre - apex
    d = np.linalg.norm(v, axis=1)
    far = d > rho
    cos_t = np.clip((v @ axis) / np.where(far, d, 1.0), -1.0, 1.0)
    reach = half + np.arcsin(np.clip(rho / np.where(far, d, 1.0), 0.0, 1.0))
    return far & (np.arccos(cos_t) > reach)


def in_reach(casters: list, light) -> list:
    """The casters (each with ``mesh.lo`` / ``mesh.hi`` and ``obj.matrix``) not :func:`out_of_reach` of ``light``."""
    if not casters:
        return []
    dark = out_of_reach(light, np.stack([box_corners(c.mesh.lo, c.mesh.hi, c.obj.matrix) for c in casters]))
    return [c for c, d in zip(casters, dark) if not d]


def box_corners(lo, hi, matrix) -> np.ndarray:
    """The 8 corners of the box ``lo``-``hi`` (mesh coordinates) in the world, (8, 3)."""
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return c @ matrix[:3, :3].T + matrix[:3, 3]


# -- per-mesh data ------------------------------------------------------------------------------------


class MeshShape:
    """What both methods need of a mesh: its adjacency, closedness and the bounds of its casters."""

    def __init__(self, mesh, adj: Adjacency):
        self.adjacency = adj
        self.name = mesh.name
        self.n_faces = len(mesh.triangles)
        self.n_records = adj.records
        two = adj.record_faces[:, 1] >= 0
        consistent = bool(np.all(adj.record_dirs[two, 0] + adj.record_dirs[two, 1] == 0))
        self.closed = adj.open_edges == 0 and adj.nonmanifold_edges == 0 and consistent
        used = mesh.positions[mesh.triangles[adj.caster_faces]].reshape(-1, 3)
        if len(used):
            self.lo, self.hi = used.min(axis=0), used.max(axis=0)
        else:
            self.lo = self.hi = np.zeros(3)
        self.size = float(np.linalg.norm(self.hi - self.lo)) or 1.0

    def light_inside_bounds(self, light_obj: np.ndarray) -> bool:
        if light_obj[3] == 0.0:
            return False
        margin = 1e-3 * self.size
        return bool(np.all(light_obj[:3] >= self.lo - margin) and np.all(light_obj[:3] <= self.hi + margin))


@dataclass(frozen=True)
class LightParams:
    """One object and light, as the volume pass needs them (all in the mesh's raw coordinates)."""

    light_obj: np.ndarray
    """(position, 1) of a point or spot light, (unit direction towards the sun, 0) of a sun."""
    front: bool
    """Only light-facing faces cast (a closed mesh with the light outside it, or ``casters=front``)."""
    tolerance: float
    """A face whose plane passes this close to the light is edge-on: it casts nothing."""
    orientation: float
    """+1, or -1 for a mirroring model matrix (it turns the windings)."""


def light_params(shape: MeshShape, matrix: np.ndarray, light, casters: str) -> LightParams:
    """The :class:`LightParams` of one object (``shape`` under ``matrix``) and light; ``casters`` is
    the technique's setting (``auto``: front-only where the mesh is closed and the light outside it)."""
    light_obj = light_in_object(light, matrix)
    if casters == "auto":
        front = shape.closed and not shape.light_inside_bounds(light_obj)
    else:
        front = casters == "front"
    if light_obj[3] == 0.0:
        tolerance = PLANE_TOLERANCE
    else:
        tolerance = PLANE_TOLERANCE * (float(np.linalg.norm(light_obj[:3])) + shape.size)
    orientation = 1.0 if np.linalg.det(matrix[:3, :3]) >= 0 else -1.0
    return LightParams(light_obj, front, tolerance, orientation)


def quad_triangles(u, w, u_inf, w_inf, positive, dtype) -> np.ndarray:
    """(K, 2, 3) triangles of the quads ``(w, u, u_inf, w_inf)`` of silhouette records: wound that way where
    ``positive`` (the record's weight m > 0), reversed elsewhere.  The per-object plan indexes vertices, the
    instanced one (:mod:`.instanced`) codes them; both wind their quads here."""
    t = np.empty((len(u), 2, 3), dtype)
    t[:, 0, 0] = w
    t[:, 0, 1] = np.where(positive, u, u_inf)
    t[:, 0, 2] = np.where(positive, u_inf, u)
    t[:, 1, 0] = w
    t[:, 1, 1] = np.where(positive, u_inf, w_inf)
    t[:, 1, 2] = np.where(positive, w_inf, u_inf)
    return t


class SilhouettePlan(MeshShape):
    """``silhouette``: one mesh's adjacency laid out for the per-light numpy work.

    Light-independent, built once per mesh: face normals and offsets (float64, contiguous), each
    record's two face slots (an empty slot points at index ``n_faces``, an always-zero sign) and
    directions, its vertices, and the caster triangles.  Volume triangles index a vertex buffer
    holding every vertex twice, ``(p, 1)`` at ``i`` and ``(p, 0)`` (extruded to infinity by the
    shader) at ``V + i`` (``shaders.SilhouetteMesh`` adds that buffer).
    """

    def __init__(self, mesh, adj: Adjacency):
        super().__init__(mesh, adj)
        self.normals = np.ascontiguousarray(adj.planes[:, :3])
        self.offsets = np.ascontiguousarray(adj.planes[:, 3])
        faces = adj.record_faces
        self.f0 = np.ascontiguousarray(np.where(faces[:, 0] >= 0, faces[:, 0], self.n_faces), np.int32)
        self.f1 = np.ascontiguousarray(np.where(faces[:, 1] >= 0, faces[:, 1], self.n_faces), np.int32)
        self.d0 = np.ascontiguousarray(adj.record_dirs[:, 0], np.int8)
        self.d1 = np.ascontiguousarray(adj.record_dirs[:, 1], np.int8)
        self.rec_u = np.ascontiguousarray(adj.record_vertices[:, 0], np.int32)
        self.rec_v = np.ascontiguousarray(adj.record_vertices[:, 1], np.int32)
        self.cap_faces = adj.caster_faces
        self.cap_tris = np.ascontiguousarray(mesh.triangles[adj.caster_faces], np.int32)
        self.n_vertices = len(mesh.positions)
        self._scratch = None

    def signs(self, light_obj: np.ndarray, orientation: float, tolerance: float, front: bool) -> np.ndarray:
        """s(t) of every face as int8, plus a trailing 0 (the empty record slot): the rule of
        sign_vert.glsl in float64 (edge-on within ``tolerance``: 0; ``front``: only +1 casts)."""
        side = self.normals @ light_obj[:3]
        if light_obj[3] != 0.0:
            side -= self.offsets * light_obj[3]
        if orientation < 0:
            side = -side
        s = np.zeros(self.n_faces + 1, np.int8)
        lit = side > tolerance
        if front:
            s[:-1] = lit
        else:
            s[:-1] = lit.view(np.int8) - (side < -tolerance).view(np.int8)
        return s

    def silhouette(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(records with m != 0, their m): m = d0 s(f0) + d1 s(f1) per record (int8, |m| <= 2)."""
        if self._scratch is None:
            self._scratch = (np.empty(self.n_records, np.int8), np.empty(self.n_records, np.int8))
        m, other = self._scratch  # in place: the two gathers are most of the time at 1M triangles
        np.take(s, self.f0, out=m)
        np.multiply(m, self.d0, out=m)
        np.take(s, self.f1, out=other)
        np.multiply(other, self.d1, out=other)
        np.add(m, other, out=m)
        records = np.flatnonzero(m)
        return records, m[records]

    def volume_triangles(self, s, records, m, caps: bool) -> dict[int, np.ndarray]:
        """Triangles (N, 3) of indices into the vertex buffer, grouped by weight magnitude.

        Record ``u < v`` gives the quad ``(v, u, u_inf, v_inf)`` (as the all-edges template) with
        weight ``m``: wound that way for ``m > 0``, reversed for ``m < 0``, drawn with weight ``|m|``.
        With ``caps``, every face with ``s != 0`` adds its near cap ``(a, b, c)`` and far cap
        ``(a_inf, c_inf, b_inf)``, wound reversed for ``s = -1``, to the weight-1 group.
        """
        v = self.n_vertices
        u, w = self.rec_u[records], self.rec_v[records]
        t = quad_triangles(u, w, u + v, w + v, m > 0, np.int32)
        size = np.abs(m)
        groups = {int(k): t[size == k].reshape(-1, 3) for k in np.unique(size)}
        if caps:
            sc = s[self.cap_faces]
            lit = sc != 0
            near = self.cap_tris[lit]
            flip = sc[lit] < 0
            near[flip] = near[flip][:, [0, 2, 1]]
            far = near[:, [0, 2, 1]] + v
            groups[1] = np.concatenate([groups.get(1, np.zeros((0, 3), np.int32)), near, far])
        return groups


# -- one light's volumes --------------------------------------------------------------------------


@dataclass(frozen=True)
class Caster:
    """A mesh object that casts: its index in the scene, the object, its mesh's per-mesh data."""

    index: int
    obj: object
    mesh: MeshShape


@dataclass(frozen=True)
class CasterVolumes:
    """What the silhouette method draws of one caster for one light (sample)."""

    caster: Caster
    params: LightParams
    zpass: bool
    """The object's box misses the hull of the near-plane rectangle and the light: z-pass, no caps."""
    groups: dict
    """weight magnitude -> volume triangles (N, 3) into the mesh's vertex buffer."""
    quads: int
    """Silhouette records drawn (m != 0)."""
    caps: int
    """Cap triangles drawn (0 for z-pass)."""
    light_space: LightSpaceVolumes | None = None
    """The camera-free half it was made from (kept between frames by the technique; it also holds the
    GPU batches of ``groups``, see :attr:`LightSpaceVolumes.batches`)."""

    @property
    def countings(self) -> set:
        """The countings it uses ("z-pass" or "z-fail"; an instanced caster's may hold both)."""
        return {"z-pass" if self.zpass else "z-fail"}

    @property
    def modes(self) -> set:
        """The caster modes it uses ("front" or "both")."""
        return {"front" if self.params.front else "both"}


class LightSpaceVolumes:
    """One caster's volumes for one light (sample) without the camera: signs, silhouette, triangles.

    Everything here follows from the mesh, the object's matrix, the light and the ``casters``
    setting, so a camera-only redraw reuses it (:func:`plan_silhouettes` with a ``cache``).  The one
    camera-dependent choice, z-pass (no caps) or z-fail (caps), picks one of two triangle sets,
    each made on first use: :meth:`groups`.  ``batches`` is the GPU side's slot for the index
    buffers of each set (``counting.draw_silhouettes`` fills it), so they are uploaded once too.
    """

    def __init__(self, caster: Caster, light, casters_mode: str):
        vm, matrix = caster.mesh, caster.obj.matrix
        self.mesh = vm
        self.params = light_params(vm, matrix, light, casters_mode)
        self.corners = box_corners(vm.lo, vm.hi, matrix)
        p = self.params
        self.signs = vm.signs(p.light_obj, p.orientation, p.tolerance, p.front)
        self.records, self.m = vm.silhouette(self.signs)
        self._groups: dict[bool, dict] = {}
        self.batches: dict[bool, dict] = {}

    def groups(self, caps: bool) -> dict:
        """weight -> triangles, with the caps (z-fail) or without (z-pass); made once per choice."""
        g = self._groups.get(caps)
        if g is None:
            g = self._groups[caps] = self.mesh.volume_triangles(self.signs, self.records, self.m, caps=caps)
        return g

    @property
    def nbytes(self) -> int:
        """Host bytes held (signs, records, triangle sets); the cache's budget counts them."""
        held = self.signs.nbytes + self.records.nbytes + self.m.nbytes
        return held + sum(t.nbytes for g in self._groups.values() for t in g.values())


def light_key(light) -> tuple:
    """What of a light (sample) shapes its volumes: its type, position and direction, by value."""
    return (
        light.type,
        np.asarray(light.position, np.float64).tobytes(),
        np.asarray(light.direction, np.float64).tobytes(),
    )


def volume_key(caster: Caster, lkey: tuple, casters_mode: str) -> tuple:
    """The key of one caster's :class:`LightSpaceVolumes`: mesh content, matrix, light, ``casters``."""
    return (caster.obj.mesh.key, np.asarray(caster.obj.matrix, np.float64).tobytes(), lkey, casters_mode)


def plan_silhouettes(
    casters, light, near_quad, radius: float, casters_mode: str, cache=None, reach=None
) -> list[CasterVolumes]:
    """Every caster's volume triangles for one light (sample): signs, silhouette, z-pass or z-fail; ``reach``
    (the real light the sample is of; None: ``light``): casters :func:`out_of_reach` of it are left out.

    ``near_quad``: the near-plane rectangle when z-pass may be used (``counting=auto``, perspective),
    else None (z-fail with caps everywhere); ``casters``: :class:`Caster` whose ``mesh`` is a
    :class:`SilhouettePlan`.  ``cache``: an object with ``get(key)`` and ``put(key, value)`` (the
    technique's :class:`VolumeCache`) that keeps each caster's :class:`LightSpaceVolumes` between
    frames; only the z-pass test (the camera's near plane against the light) runs again then."""
    hull = None if near_quad is None else zpass_hull(near_quad, light, ZPASS_MARGIN * radius)
    lkey = light_key(light) if cache is not None else None
    casters = in_reach(casters, light if reach is None else reach)
    out = []
    for c in casters:
        ls = None
        if cache is not None:
            key = volume_key(c, lkey, casters_mode)
            ls = cache.get(key)
        if ls is None:
            ls = LightSpaceVolumes(c, light, casters_mode)
            if cache is not None:
                cache.put(key, ls)
        zpass = hull is not None and outside_hull(hull, ls.corners)
        groups = ls.groups(caps=not zpass)
        n_caps = sum(len(t) for t in groups.values()) - 2 * len(ls.records)
        out.append(CasterVolumes(c, ls.params, zpass, groups, len(ls.records), n_caps, ls))
    return out


class VolumeCache:
    """The technique's :class:`LightSpaceVolumes` by :func:`volume_key`, kept from one frame to the next.

    A frame marks what it uses (:meth:`get` / :meth:`put`); :meth:`end_frame` drops the rest, so
    moved objects, changed lights and settings leave nothing behind.  At most ``budget`` host
    bytes are kept (a soft-shadowed light plans one set per sample): past it a plan is used for
    the frame and not kept.  ``counters``: ``volumes_planned`` (made anew), ``volumes_reused``
    (taken from the last frame), ``volumes_uncached`` (past the budget).
    """

    def __init__(self, budget: int):
        self.budget = budget
        self._items: dict = {}
        self._used: dict = {}
        self._bytes = 0
        self.counters = {"volumes_planned": 0, "volumes_reused": 0, "volumes_uncached": 0}

    def get(self, key):
        ls = self._used.get(key)
        if ls is None:
            ls = self._items.get(key)
            if ls is None:
                return None
            self._used[key] = ls
        self.counters["volumes_reused"] += getattr(ls, "count", 1)  # an instanced caster counts its instances
        return ls

    def put(self, key, ls) -> None:
        self.counters["volumes_planned"] += getattr(ls, "count", 1)
        if self._bytes + ls.nbytes > self.budget:
            self.counters["volumes_uncached"] += getattr(ls, "count", 1)
            return
        self._used[key] = self._items[key] = ls
        self._bytes += ls.nbytes

    def end_frame(self) -> None:
        """Keep only what this frame used."""
        self._items, self._used = self._used, {}
        self._bytes = sum(ls.nbytes for ls in self._items.values())

    def clear(self) -> None:
        self._items, self._used, self._bytes = {}, {}, 0

    def __len__(self) -> int:
        return len(self._items)


# -- reading the counts ------------------------------------------------------------------------------


def debug_image(counts: np.ndarray, layers: np.ndarray, lights) -> np.ndarray:
    """(H, W, 3) linear RGB: each light's volumes as coloured fog, its shadowed surface brighter.

    ``layers`` is, per light, the number of volume faces in front of the surface (or the
    background); ``counts`` the z-fail count (non-zero: shadowed).
    """
    img = np.zeros(counts.shape[1:] + (3,), np.float32)
    for i, light in enumerate(lights):
        tint = np.asarray(light.color, np.float32)
        tint = tint / max(float(tint.max()), 1e-6)
        fog = 1.0 - np.exp(-0.15 * layers[i])
        shadowed = (np.abs(counts[i]) > COUNT_EPS).astype(np.float32)
        img += tint * (0.5 * fog + 0.35 * shadowed)[..., None]
    return np.clip(img, 0.0, 1.0)
