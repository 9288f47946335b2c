"""Shadow volumes of an instanced object (``SceneObject.instances``), planned for every instance at once.

The per-object path (:mod:`.planning`) plans one caster per Python call; an object with 10,000 instances
would be 10,000 calls per light sample.  Here the same rules run over all instances with numpy:

- :func:`instance_lights`: the light in every instance's raw mesh coordinates (batched inverse), with each
  instance's front-only flag, edge-on tolerance and winding (:func:`.planning.light_params`, vectorised);
- :class:`InstancedLightSpace`: every instance's face signs ``(F + 1, N)``, the silhouette records with
  their multiplicities (instance-major), their volume triangles as *codes*, and the caps of any subset of
  instances on demand: what :class:`.planning.LightSpaceVolumes` holds for one caster, for all at once,
  kept between frames by the same :class:`.planning.VolumeCache`;
- :func:`plan_instanced`: the camera's part per frame: each instance's z-pass test against the hull of
  the near-plane rectangle and the light, and the instances whose volume cannot reach the view (culled).

A volume vertex is one int32 *code* ``instance * 4V + 2 * vertex + (weight - 1)``: ``vertex`` indexes the
mesh's doubled vertex buffer (``< V``: in place, ``>= V``: extruded to infinity), so the instanced vertex
stage (``silhouette_instanced_vert.glsl``) fetches the vertex, the instance's matrices and light by it and
does the per-object stage's arithmetic: the same volumes, drawn in one or two draws per light sample.
Plain numpy, no Blender (``tests/unit/test_shadow_volume_instanced.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .planning import PLANE_TOLERANCE, ZPASS_MARGIN, quad_triangles, zpass_hull

CODE_LIMIT = 1 << 31
"""Codes are int32: an object whose ``count * 4 * V`` reaches it casts one object per instance instead."""
MAX_GAP = 16
"""Culled instances a z-pass draw range may run across (drawing them costs vertex work, no fragment)."""
CHUNK = 1024
"""Instances per numpy block of the sign and multiplicity work (bounds the float64 scratch to F x CHUNK)."""


def fits(n_vertices: int, count: int) -> bool:
    """Whether ``count`` instances of a mesh of ``n_vertices`` vertices fit the int32 codes."""
    return count * 4 * max(n_vertices, 1) < CODE_LIMIT


@dataclass(frozen=True)
class InstancedCaster:
    """An instanced mesh object that casts: its index in the scene, the object, its mesh's
    :class:`.planning.SilhouettePlan`, and the matrices of its instances that cast (invertible ones)."""

    index: int
    obj: object
    mesh: object
    matrices: np.ndarray


def det3(a: np.ndarray) -> np.ndarray:
    """Determinants of ``(N, 3, 3)`` matrices in closed form (``np.linalg.det`` runs LAPACK once per matrix:
    seconds for 10,000 on a loaded machine)."""
    return np.einsum("ni,ni->n", a[:, 0], np.cross(a[:, 1], a[:, 2]))


def invertible_rows(m: np.ndarray) -> np.ndarray:
    """Per matrix ``(N, 4, 4)``: :func:`.planning.invertible`, vectorised."""
    finite = np.all(np.isfinite(m.reshape(len(m), -1)), axis=1)
    a = np.where(finite[:, None, None], m[:, :3, :3], 0.0)
    scale = np.abs(a).reshape(len(m), -1).max(axis=1)
    return finite & (scale > 0.0) & (np.abs(det3(a)) > 1e-12 * scale**3)


def inverse_rows(m: np.ndarray) -> np.ndarray:
    """Inverses of ``(N, 4, 4)`` matrices: affine ones (last row 0 0 0 1) in closed form (the 3x3 part's
    adjugate over its determinant), any other through ``np.linalg.inv``."""
    if not np.all(m[:, 3] == (0.0, 0.0, 0.0, 1.0)):
        return np.linalg.inv(m)
    a = m[:, :3, :3]
    adj = np.stack([np.cross(a[:, 1], a[:, 2]), np.cross(a[:, 2], a[:, 0]), np.cross(a[:, 0], a[:, 1])], axis=2)
    out = np.zeros_like(m)
    out[:, :3, :3] = adj / det3(a)[:, None, None]
    out[:, :3, 3] = -np.einsum("nij,nj->ni", out[:, :3, :3], m[:, :3, 3])
    out[:, 3, 3] = 1.0
    return out


@dataclass(frozen=True)
class InstanceLights:
    """:class:`.planning.LightParams` of every instance, as arrays."""

    light_obj: np.ndarray
    """(N, 4) the light in each instance's raw mesh coordinates."""
    front: np.ndarray
    """(N,) bool: only light-facing faces cast."""
    tolerance: np.ndarray
    """(N,) edge-on tolerance."""
    orientation: np.ndarray
    """(N,) +1, or -1 for a mirroring matrix."""


def instance_lights(shape, matrices: np.ndarray, light, casters: str) -> InstanceLights:
    """The light in every instance's coordinates and its per-instance parameters (the rules of
    :func:`.planning.light_in_object` and :func:`.planning.light_params`)."""
    inv = inverse_rows(matrices)
    n = len(matrices)
    out = np.zeros((n, 4))
    if light.type == "sun":
        d = np.einsum("nij,j->ni", inv[:, :3, :3], -np.asarray(light.direction, np.float64))
        out[:, :3] = d / np.maximum(np.linalg.norm(d, axis=1), 1e-30)[:, None]
    else:
        out[:] = np.einsum("nij,j->ni", inv, np.append(np.asarray(light.position, np.float64), 1.0))
    if casters == "auto":
        margin = 1e-3 * shape.size
        inside = np.all((out[:, :3] >= shape.lo - margin) & (out[:, :3] <= shape.hi + margin), axis=1)
        front = np.full(n, shape.closed) & ~(inside & (out[:, 3] != 0.0))
    else:
        front = np.full(n, casters == "front")
    if light.type == "sun":
        tol = np.full(n, PLANE_TOLERANCE)
    else:
        tol = PLANE_TOLERANCE * (np.linalg.norm(out[:, :3], axis=1) + shape.size)
    orient = np.where(det3(matrices[:, :3, :3]) >= 0, 1.0, -1.0)
    return InstanceLights(out, front, tol, orient)


def instance_signs(plan, lights: InstanceLights) -> np.ndarray:
    """s(t) of every face for every instance, ``(N, F + 1)`` int8 with a trailing zero column (the empty
    record slot): :meth:`.planning.SilhouettePlan.signs` per row.  The winding's sign is folded into the
    light (a negation is exact) and the plane offset into one matmul with the face planes ``(n, -d)``."""
    n = len(lights.light_obj)
    s = np.zeros((n, plan.n_faces + 1), np.int8)
    planes = np.ascontiguousarray(np.concatenate([plan.normals, -plan.offsets[:, None]], axis=1).T)  # (4, F)
    for a in range(0, n, CHUNK):
        b = min(a + CHUNK, n)
        side = (lights.light_obj[a:b] * lights.orientation[a:b, None]) @ planes  # (n, F)
        tol = lights.tolerance[a:b, None]
        lit = side > tol
        unlit = side < -tol
        unlit &= ~lights.front[a:b, None]
        np.subtract(lit.view(np.int8), unlit.view(np.int8), out=s[a:b, :-1])
    return s


def silhouettes(plan, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(instance, record, m) of every record with ``m != 0``, instance-major: m = d0 s(f0) + d1 s(f1)."""
    n = len(s)
    inst, rec, mult = [], [], []
    d0, d1 = plan.d0[None, :], plan.d1[None, :]
    for a in range(0, n, CHUNK):
        b = min(a + CHUNK, n)
        m = np.take(s[a:b], plan.f0, axis=1)
        m *= d0
        other = np.take(s[a:b], plan.f1, axis=1)
        other *= d1
        m += other
        i, r = np.nonzero(m)
        inst.append(i.astype(np.int32) + a)
        rec.append(r.astype(np.int32))
        mult.append(m[i, r])
    return np.concatenate(inst), np.concatenate(rec), np.concatenate(mult).astype(np.int8)


def record_codes(plan, inst, rec, m) -> np.ndarray:
    """(K, 2, 3) codes of the records' quads, (v, u, u_inf, v_inf) wound by the sign of m (the rule of
    :meth:`.planning.SilhouettePlan.volume_triangles`), the weight |m| in each code's low bit."""
    v = plan.n_vertices
    base = inst.astype(np.int64) * (4 * v) + (np.abs(m) - 1)
    u, w = 2 * plan.rec_u[rec].astype(np.int64), 2 * plan.rec_v[rec].astype(np.int64)
    t = quad_triangles(u, w, u + 2 * v, w + 2 * v, m > 0, np.int64)
    return (t + base[:, None, None]).astype(np.int32)


def cap_codes(plan, s: np.ndarray, selected: np.ndarray) -> np.ndarray:
    """(2K, 3) codes of the near and far caps of the instances ``selected`` (indices): each face with
    s != 0, reversed for s = -1, weight 1."""
    v = plan.n_vertices
    sc = s[selected][:, plan.cap_faces]  # (n_sel, C)
    i, c = np.nonzero(sc)
    near = plan.cap_tris[c].astype(np.int64)
    flip = sc[i, c] < 0
    near[flip] = near[flip][:, [0, 2, 1]]
    base = selected[i].astype(np.int64) * (4 * v)
    near = 2 * near + base[:, None]
    far = near[:, [0, 2, 1]] + 2 * v
    return np.concatenate([near, far]).astype(np.int32)


class InstancedLightSpace:
    """Every instance's volumes for one light (sample) without the camera (cf. :class:`.planning.LightSpaceVolumes`).

    ``signs``: ``(N, F + 1)`` int8.

    ``codes``: the silhouette quads of all instances, instance-major, ``(K, 2, 3)``, with ``starts``
    (N + 1) the first quad of each instance; caps of a subset are made on demand (:meth:`caps`).
    ``batches`` is the GPU side's slot for the vertex buffers of the last frame's sets."""

    def __init__(self, plan, matrices: np.ndarray, light, casters_mode: str):
        self.mesh = plan
        self.count = len(matrices)
        self.lights = instance_lights(plan, matrices, light, casters_mode)
        self.signs = instance_signs(plan, self.lights)
        inst, rec, m = silhouettes(plan, self.signs)
        self.codes = record_codes(plan, inst, rec, m)
        self.starts = np.searchsorted(inst, np.arange(self.count + 1)).astype(np.int64)
        self.batches: dict = {}
        self._caps: dict = {}

    def quads(self, selected: np.ndarray) -> np.ndarray:
        """(k, 3) triangle codes of the silhouette quads of the instances ``selected`` (sorted indices)."""
        counts = self.starts[selected + 1] - self.starts[selected]
        if len(selected) == self.count:
            return self.codes.reshape(-1, 3)
        first = np.repeat(self.starts[selected] - np.cumsum(counts) + counts, counts)
        idx = first + np.arange(int(counts.sum()))
        return self.codes[idx].reshape(-1, 3)

    def caps(self, selected: np.ndarray) -> np.ndarray:
        """Cap triangle codes of the instances ``selected``, kept for the last subset asked."""
        key = selected.tobytes()
        if key not in self._caps:
            self._caps = {key: cap_codes(self.mesh, self.signs, selected)}
        return self._caps[key]

    @property
    def nbytes(self) -> int:
        held = self.signs.nbytes + self.codes.nbytes + self.starts.nbytes
        return held + sum(c.nbytes for c in self._caps.values())


def instance_corners(plan, matrices: np.ndarray) -> np.ndarray:
    """World corners (N, 8, 3) of the mesh's caster bounds under each instance."""
    lo, hi = plan.lo, plan.hi
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return np.einsum("nij,kj->nki", matrices[:, :3, :3], c) + matrices[:, None, :3, 3]


def zpass_rows(corners: np.ndarray, near_quad, light, radius: float) -> np.ndarray:
    """(N,) bool: the instance's box lies outside the z-pass hull (:func:`.planning.outside_hull` per row)."""
    if near_quad is None:
        return np.zeros(len(corners), bool)
    normals, offsets = zpass_hull(near_quad, light, ZPASS_MARGIN * radius)
    if not len(normals):
        return np.zeros(len(corners), bool)
    return np.any(np.all(corners @ normals.T > offsets, axis=1), axis=1)


def reaches_view(corners: np.ndarray, vp: np.ndarray, light, radius: float) -> np.ndarray:
    """(N,) bool: the instance's shadow volume may touch the view (False: culled, it draws no fragment).

    The volume lies in the hull of the box corners and their rays away from the light; it is left out
    when every corner and every ray direction lies outside one of the view's side or near planes
    (the volume projection ``vp`` has no far plane)."""
    planes = np.stack([vp[3] + vp[0], vp[3] - vp[0], vp[3] + vp[1], vp[3] - vp[1], vp[3] + vp[2]])
    planes = planes / np.maximum(np.linalg.norm(planes[:, :3], axis=1), 1e-30)[:, None]
    if light.type == "sun":
        away = np.broadcast_to(np.asarray(light.direction, np.float64), corners.shape)
    else:
        away = corners - np.asarray(light.position, np.float64)
    norm = np.linalg.norm(away, axis=2, keepdims=True)
    away = away / np.where(norm > 0, norm, 1.0)
    at = corners @ planes[:, :3].T + planes[:, 3]  # (N, 8, 5)
    towards = away @ planes[:, :3].T
    out = np.all(at < -1e-4 * radius, axis=1) & np.all(towards < -1e-6, axis=1) & np.all(norm > 0, axis=1)
    return ~np.any(out, axis=1)


def quad_runs(selected: np.ndarray, other: np.ndarray, starts: np.ndarray, max_gap: int = MAX_GAP) -> np.ndarray:
    """(k, 2) ranges ``[a, b)`` of quads (of the instance-major set, instance ``i`` at ``starts[i]`` on) that
    draw every instance of ``selected`` and none of ``other`` (sorted indices); an instance in neither is
    culled and may be drawn (its volume adds nothing to the view), which joins runs across it unless more
    than ``max_gap`` of them lie between."""
    if not len(selected):
        return np.zeros((0, 2), np.int64)
    mark = np.zeros(len(starts) - 1, np.int64)
    mark[other] = 1
    blocked = np.cumsum(mark)[selected]
    cut = np.flatnonzero((np.diff(blocked) != 0) | (np.diff(selected) > max_gap + 1))
    first = selected[np.concatenate([[0], cut + 1])]
    last = selected[np.concatenate([cut, [len(selected) - 1]])]
    runs = np.stack([starts[first], starts[last + 1]], axis=1)
    return runs[runs[:, 1] > runs[:, 0]]


@dataclass
class InstancedVolumes:
    """What the silhouette method draws of one instanced caster for one light (sample)."""

    caster: object
    light_space: InstancedLightSpace
    zpass: np.ndarray
    """Indices of the instances counted z-pass (no caps)."""
    zfail: np.ndarray
    """Indices of the instances counted z-fail (with caps)."""
    culled: int
    quads: int
    caps: int
    runs: np.ndarray
    """(k, 2) quad ranges of the full silhouette set that draw the z-pass instances (:func:`quad_runs`)."""

    @property
    def countings(self) -> set:
        return {name for name, sel in (("z-pass", self.zpass), ("z-fail", self.zfail)) if len(sel)}

    @property
    def modes(self) -> set:
        front = self.light_space.lights.front
        return {name for name, on in (("front", front.any()), ("both", (~front).any())) if on}


def plan_instanced(
    caster, ls: InstancedLightSpace, light, near_quad, vp, radius: float, reach=None
) -> InstancedVolumes:
    """The camera's part of one instanced caster's volumes: z-pass or z-fail per instance, culled ones (out of
    the view, or :func:`~.planning.out_of_reach` of ``reach``, the real light of the sample ``light``)."""
    from .planning import out_of_reach

    corners = instance_corners(ls.mesh, caster.matrices)
    zp = zpass_rows(corners, near_quad, light, radius)
    seen = reaches_view(corners, vp, light, radius) & ~out_of_reach(light if reach is None else reach, corners)
    zpass, zfail = np.flatnonzero(zp & seen), np.flatnonzero(~zp & seen)
    counts = ls.starts[1:] - ls.starts[:-1]
    quads = int(counts[zpass].sum() + counts[zfail].sum())
    caps = len(ls.caps(zfail)) if len(zfail) else 0
    runs = quad_runs(zpass, zfail, ls.starts)
    return InstancedVolumes(caster, ls, zpass, zfail, int(len(corners) - seen.sum()), quads, caps, runs)


def instance_texels(vp, view_matrix, matrices, light_obj, clip, texels: int, width: int) -> np.ndarray:
    """The instance texture ``(rows, width, 4)`` float32: per instance ``texels`` texels: the columns of
    ``vp @ M`` (as the per-object uniform block's mvp), the depth row ``-(view @ M)[2]``, the light in
    its coordinates, the clip planes ``clip @ M`` (zero when ``clip`` is None)."""
    n = len(matrices)
    per_row = width // texels
    rows = max(1, -(-n // per_row))
    out = np.zeros((rows * per_row, texels, 4), np.float32)
    out[:n, :4] = (vp @ matrices).astype(np.float32).transpose(0, 2, 1)  # matmul, as the per-object block
    out[:n, 4] = -(view_matrix @ matrices)[:, 2]
    out[:n, 5] = light_obj
    if clip is not None:
        out[:n, 6:12] = clip @ matrices
    return out.reshape(rows, per_row * texels, 4)


def plan_instanced_casters(
    casters, light, near_quad, vp, radius: float, casters_mode: str, cache=None, reach=None
) -> list:
    """:class:`InstancedVolumes` of every :class:`InstancedCaster` for one light (sample) (``reach``: the real
    light, see :func:`plan_instanced`); ``cache`` (the
    technique's :class:`.planning.VolumeCache`) keeps each one's :class:`InstancedLightSpace` between frames,
    keyed by the mesh content, every instance's matrix, the light and ``casters``."""
    from .planning import light_key

    lkey = light_key(light) if cache is not None else None
    out = []
    for c in casters:
        ls = key = None
        if cache is not None:
            key = ("instanced", c.obj.mesh.key, c.matrices.tobytes(), lkey, casters_mode)
            ls = cache.get(key)
        if ls is None:
            ls = InstancedLightSpace(c.mesh, c.matrices, light, casters_mode)
            if cache is not None:
                cache.put(key, ls)
        out.append(plan_instanced(c, ls, light, near_quad, vp, radius, reach))
    return out
