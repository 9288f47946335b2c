"""Shadow-map planning in plain numpy: each light's slots (layers), their frusta, the casters'
support points, screen-matched map sizes and the lights' shadow footprints on screen.

Nothing here imports Blender or the GPU (``tests/unit/test_shadow_map_plan.py`` proves it): what
needs ``bmesh`` (the convex hull of :func:`support_points`) is passed in as a function by the
technique.

1. **Light slots** (:func:`light_slots`).  A sun gets one orthographic slot, fitted tightly
   around the shadow casters as seen along its direction; a spot light (cone up to 120 degrees)
   one perspective slot whose window is the cone narrowed to the casters; a point light (or a
   wider spot) up to six cube faces, each narrowed to the casters it sees, and faces that see no
   caster get no layer at all.  Every window is square and padded by the filter's reach, so a
   kernel never runs off the map next to a caster.  The floor of the scene is a caster only for
   a light below its plane (:func:`light_below_plane`: a plane cannot shadow anything on the side
   the light is on), so it costs no texels and can have no acne.
2. **Sizes** (:func:`screen_map_size`): with ``resolution`` 'screen', about two texels per pixel
   of the casters on screen.
3. **Footprints** (:func:`shadow_footprint`): the pixels where a light's shadows can fall, the
   scissor of the one-pass visibility draw.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...core import lightshape
from ...core.instances import box_corners
from ...core.view import look_at, orthographic
from .cascades import cascade_windows
from .settings import MIN_SIZE, margin_texels

MAX_SLOTS = 128
"""Shadow-map layers one frame may use (the slot uniform block is sized for this many)."""
CUBE_SPOT_ANGLE = math.radians(120.0)
"""Spot cones wider than this use cube faces like a point light (one frustum would smear texels)."""
LAYOUT_CODE = {"single": 0, "cube": 1, "cascade": 2, "samples": 3}
"""How a light's slots are laid out, as ``LightSlots.slot_layout`` stores it (shader: LAYOUT_* defines)."""
NEAR_EPS = 1e-3
"""Closest a caster may come to a light before a slot stops narrowing its window (bounding radii)."""
DEPTH_PAD = 0.01
"""Share of the depth range added before near and after far."""

# cube faces in the shader's order +X, -X, +Y, -Y, +Z, -Z, with an up vector each
CUBE_FACES = (
    ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ((-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
)


def frustum(left, right, bottom, top, near, far) -> np.ndarray:
    """OpenGL off-centre perspective projection (``glFrustum``), window given at ``near``."""
    m = np.zeros((4, 4))
    m[0, 0] = 2.0 * near / (right - left)
    m[1, 1] = 2.0 * near / (top - bottom)
    m[0, 2] = (right + left) / (right - left)
    m[1, 2] = (top + bottom) / (top - bottom)
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


@dataclass
class Slot:
    """One shadow-map layer's view of the scene from a light."""

    view: np.ndarray  # world -> light view (looks down -Z)
    proj: np.ndarray  # light view -> clip
    near: float  # linear depth range along the axis
    far: float
    perspective: bool
    texel_const: float  # world size of one texel: texel_const + texel_per_dist * distance
    texel_per_dist: float
    face: int = 0
    layer: int = -1
    resolution: int = 0  # texels across the window (the light's own size; <= the array's)
    texel_at_casters: float = 0.0  # world size of a texel at the casters' mean distance (a report figure)
    cascade: object = None  # a sun's cascade: the view depths it covers (.cascades.Cascade)
    sample: object = None  # a large light's point this slot is drawn from (a point-like core.scene.Light)

    @property
    def view_proj(self) -> np.ndarray:
        """World -> clip of the slot's own ``resolution``^2 viewport (what the depth pass draws with)."""
        return self.proj @ self.view

    def lookup_matrix(self, array_size: int) -> np.ndarray:
        """World -> clip of the whole layer, whose ``viewport`` square the slot's depth pass drew into.

        Clip x in [-1, 1] lands on texels [o, o + resolution] of the layer, so the layer's x is
        ``k x + c`` with k = resolution / size and c = (2 o + resolution) / size - 1 (0 when the
        square is exactly centred; not when size - resolution is odd)."""
        o = self.viewport(array_size)[0]
        k = self.resolution / array_size
        c = (2.0 * o + self.resolution) / array_size - 1.0
        m = np.diag([k, k, 1.0, 1.0])
        m[0, 3] = m[1, 3] = c  # times w: exact for perspective views too
        return m @ self.view_proj

    def viewport(self, array_size: int) -> tuple[int, int, int, int]:
        o = (array_size - self.resolution) // 2
        return (o, o, self.resolution, self.resolution)

    def texels_per_unit(self, array_size: int) -> float:
        """Texels of the layer per unit of view x (orthographic) or of view x / distance (perspective).

        Both map to layer x through the projection's x scale times the square's share of the
        layer (``lookup_matrix``'s k), then half the layer's width per unit of clip x."""
        return 0.5 * array_size * (self.resolution / array_size) * float(self.proj[0, 0])

    @property
    def axis(self) -> np.ndarray:
        """(a, w) with distance along the axis = a . p + w (the view's -Z row)."""
        return -self.view[2]


def _square_window(lo: np.ndarray, hi: np.ndarray, margin_texels: int, size: int) -> tuple[float, float, float]:
    """Centre and half-width of a square window around ``lo..hi`` padded by ``margin_texels`` texels."""
    cx, cy = (lo + hi) / 2.0
    half = max(float(np.max(hi - lo)) / 2.0, 1e-9)
    half *= size / (size - 2.0 * margin_texels)
    return float(cx), float(cy), half


def _perspective_slot(eye, forward, up, points, far, limit, margin, size, radius, face=0) -> Slot | None:
    """A perspective slot from ``eye`` along ``forward``, its window ``[-limit, limit]^2`` (tangent
    units) narrowed to the casters ``points``; ``None`` when no caster is inside the window."""
    view = look_at(eye, eye + np.asarray(forward), up)
    v = points @ view[:3, :3].T + view[:3, 3]
    dist = -v[:, 2]
    eps = NEAR_EPS * radius
    front = dist > eps
    if not np.any(front):
        return None
    if np.all(front):
        tan = v[:, :2] / dist[:, None]
        lo = np.maximum(tan.min(axis=0), -limit)
        hi = np.minimum(tan.max(axis=0), limit)
        if np.any(lo > hi):
            return None
        near = float(dist.min()) * (1.0 - DEPTH_PAD)
    else:  # casters around the light: the whole window, near the light
        lo, hi = np.array([-limit, -limit]), np.array([limit, limit])
        near = eps
    cx, cy, half = _square_window(lo, hi, margin, size)
    far = max(far, float(dist.max())) * (1.0 + DEPTH_PAD) + eps
    proj = frustum((cx - half) * near, (cx + half) * near, (cy - half) * near, (cy + half) * near, near, far)
    per_dist = 2.0 * half / size
    at = per_dist * float(dist[front].mean())
    return Slot(view, proj, near, far, True, 0.0, per_dist, face=face, resolution=size, texel_at_casters=at)


def light_slots(light, casters: np.ndarray, receivers: np.ndarray, size: int, margin: int, radius: float) -> tuple:
    """The slots of one light: ``(layout, [Slot | None, ...])``.

    ``casters`` are world points whose hull holds every shadow caster (mesh vertices),
    ``receivers`` the corners of the whole scene's bounds (they only extend the far plane).
    ``layout`` is ``"single"`` (one slot) or ``"cube"`` (six faces, ``None`` where empty).
    A sun's view origin is the centre of the casters' box: it moves only when the box does, so a caster
    moved inside it keeps the slot (and every other caster's depths, see the technique's partial redraw).
    """
    if len(casters) == 0:
        return ("single", [None])
    if light.type == "sun":
        d = light.direction
        centre = (casters.min(axis=0) + casters.max(axis=0)) / 2.0
        view = look_at(centre, centre + d)
        v = casters @ view[:3, :3].T + view[:3, 3]
        r = receivers @ view[:3, :3].T + view[:3, 3]
        lo, hi = v[:, :2].min(axis=0), v[:, :2].max(axis=0)
        cx, cy, half = _square_window(lo, hi, margin, size)
        near = float((-v[:, 2]).min())
        far = float(max((-v[:, 2]).max(), (-r[:, 2]).max()))
        pad = DEPTH_PAD * (far - near) + 1e-4 * radius
        near, far = near - pad, far + pad
        proj = orthographic(cx - half, cx + half, cy - half, cy + half, near, far)
        texel = 2.0 * half / size
        return ("single", [Slot(view, proj, near, far, False, texel, 0.0, resolution=size, texel_at_casters=texel)])
    far = float(np.linalg.norm(receivers - light.position, axis=1).max())
    if light.type == "spot" and light.spot_angle <= CUBE_SPOT_ANGLE:
        limit = max(math.tan(light.spot_angle / 2.0), 1e-5)
        d = light.direction
        up = (0.0, 0.0, 1.0) if abs(d[2]) < 0.99 else (0.0, 1.0, 0.0)
        slot = _perspective_slot(light.position, d, up, casters, far, limit, margin, size, radius)
        return ("single", [slot])
    faces = []
    for i, (forward, up) in enumerate(CUBE_FACES):
        faces.append(_perspective_slot(light.position, forward, up, casters, far, 1.0, margin, size, radius, face=i))
    return ("cube", faces)


def sun_cascades(light, single: Slot, casters, receivers, size, margin, view, settings) -> list | None:
    """The sun's cascade slots (:func:`.cascades.cascade_windows`) in the light view and depth range of
    its ``single`` slot, or None where that one slot does as well."""
    windows = cascade_windows(light, casters, receivers, size, margin, single.view, view, settings)
    if windows is None:
        return None
    out = []
    for (left, right, bottom, top), cascade in windows:
        proj = orthographic(left, right, bottom, top, single.near, single.far)
        texel = (right - left) / size
        s = Slot(single.view, proj, single.near, single.far, False, texel, 0.0, face=cascade.index, resolution=size)
        s.texel_at_casters, s.cascade = texel, cascade
        out.append(s)
    return out


SAMPLE_MIN_RATIO = 0.2
"""A point, spot or area light gets maps from several points of its shape when its size (a sphere's
radius, half an area light's larger side) is at least this share of its distance to the casters' centre."""
SAMPLE_LAYER_BUDGET = 64
"""Layers the sampled lights of a frame may fill (of :data:`MAX_SLOTS`); past it a light keeps its centre's maps."""
MAX_SAMPLE_MAPS = 6
"""Points of a sampled light: each is one entry of its ``LightSlots.faces_xy``/``faces_z`` (its first
slot times 64 plus the mask of its cube faces that have one, see ``iface.shadow_block``)."""


def _large_for_its_distance(light, casters: np.ndarray, count: int) -> bool:
    """Whether ``light`` is drawn from ``count`` points (see :func:`sample_slots`): a point, spot or area
    light with a size at least :data:`SAMPLE_MIN_RATIO` of its distance to the casters' box centre."""
    if count < 2 or light.type == "sun" or not lightshape.has_size(light) or len(casters) == 0:
        return False
    centre = (casters.min(axis=0) + casters.max(axis=0)) / 2.0
    extent = 0.5 * max(light.size) if light.type == "area" else light.radius
    return extent >= SAMPLE_MIN_RATIO * float(np.linalg.norm(centre - light.position))


def _plane_faces(points: np.ndarray, light) -> bool:
    """Whether a caster is flat (its points in one plane, within 1e-6 of its size) with the whole light
    (a sphere or an area light's shape) strictly on one side: such a plane (a floor) shadows only what
    lies behind it, so a sampled light's maps leave it out (the floor's own rule, ``light_casters``;
    a receiver behind it reads lit)."""
    if light.type == "sun" or len(points) < 3:
        return False
    c = points.mean(axis=0)
    _, sv, vt = np.linalg.svd(points - c, full_matrices=False)
    if sv[0] <= 0.0 or sv[-1] > 1e-6 * sv[0]:
        return False
    extent = 0.5 * max(light.size) if light.type == "area" else light.radius
    return abs(float(np.dot(light.position - c, vt[-1]))) > extent * 1.01 + 1e-9


def sample_slots(light, casters, receivers, size, margin, radius, count: int) -> list | None:
    """A large light's slots: the cube faces (narrowed to the casters, empty ones left out, as a point
    light's) of each of ``count`` points of its shape (:func:`.core.lightshape.sample_lights`, the points
    the soft shadow volumes use); each slot's ``sample`` is its point's light.  None where one map set
    from the centre is used: a sun, a light without a size or small for its distance
    (:data:`SAMPLE_MIN_RATIO`)."""
    count = min(int(count), MAX_SAMPLE_MAPS)
    if not _large_for_its_distance(light, casters, count):
        return None
    centre = (casters.min(axis=0) + casters.max(axis=0)) / 2.0
    out = []
    for point in lightshape.sample_lights(light, count, centre):
        as_point = dataclasses.replace(point, type="point")
        _, faces = light_slots(as_point, casters, receivers, size, margin, radius)
        for s in faces:
            if s is not None:
                s.sample = point
                out.append(s)
    return out


_DIRECTIONS = np.array(
    [(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)], np.float64
)
"""The 26 directions of :func:`hull_candidates`' inner polytope: the axes, the face and the space diagonals."""


@functools.lru_cache(maxsize=32)
def _triples(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every triple ``a < b < c`` of ``range(n)`` as three index arrays (made once per ``n``: up to 2,600)."""
    t = np.array([(a, b, c) for a in range(n) for b in range(a + 1, n) for c in range(b + 1, n)], np.int64)
    t = t.reshape(-1, 3).T.copy()
    t.flags.writeable = False  # shared by every call
    return t[0], t[1], t[2]


_HULL_BLOCK = 1024
"""Rows of :func:`hull_candidates`' point-in-polytope test at a time."""

HULL_FILTER_MIN = 1024
"""Fewest points :func:`hull_candidates` filters (fewer: the ``bmesh`` hull of them all costs no more than the
filter).  Measured (``bmesh`` hull alone -> filter + hull of what it keeps): a bucket of small objects 3,500
points 9 -> 4 ms, the bunny's 34,834 99 -> 44 ms, the rocker arm's 10,044 17.5 -> 17.7 ms."""


def hull_candidates(pts: np.ndarray) -> np.ndarray:
    """Indices of the points of ``pts`` (N, 3) that may be vertices of their convex hull: every point but those
    strictly inside the polytope spanned by the extremes along :data:`_DIRECTIONS` (the Akl-Toussaint
    heuristic), which cannot be.  The hull of what is kept is the hull of all (the points left out lie inside
    it), so :func:`support_points` hands the (slow, one vertex at a time) ``bmesh`` hull fewer points: a merged
    bucket of small objects on a floor a tenth of them.  Every facet plane of that polytope is found by trying
    every triple of its (at most 26) vertices; a point is left out only when it lies inside each of them by 1e-7
    of the points' extent.  A degenerate set (fewer than 4 extremes, all in one plane) keeps every point."""
    n = len(pts)
    every = np.arange(n)
    if n < HULL_FILTER_MIN:
        return every
    ext = np.unique(np.argmax(pts @ _DIRECTIONS.T, axis=0))
    e = pts[ext]
    span = float(np.max(pts.max(axis=0) - pts.min(axis=0)))
    if len(e) < 4 or not np.isfinite(span) or span <= 0.0:
        return every
    i, j, k = _triples(len(e))
    normals = np.cross(e[j] - e[i], e[k] - e[i])
    length = np.linalg.norm(normals, axis=1)
    ok = length > 0.0  # (a noisy normal of a near-collinear triple is tested like any: only planes that hold
    # every extreme on one side are kept, so each keeps the polytope; leaving out none keeps every facet)
    normals, i = normals[ok] / length[ok, None], i[ok]
    offsets = np.einsum("fc,fc->f", normals, e[i])
    side = e @ normals.T - offsets  # (extremes, planes)
    tol = 1e-9 * span
    out = np.all(side <= tol, axis=0)
    inn = np.all(side >= -tol, axis=0)
    normals = np.concatenate([normals[out], -normals[inn]])
    offsets = np.concatenate([offsets[out], -offsets[inn]])
    if len(normals) < 4:  # all in one plane (both sides hold every extreme) or worse: no solid to test against
        return every
    # one plane per facet (the triples of one facet give it again and again)
    _, first = np.unique(np.round(np.column_stack([normals, offsets / span]) * 1e9), axis=0, return_index=True)
    normals, offsets = normals[first], offsets[first]
    # in blocks of rows: one (N, planes) temporary of a few MB cost 3-4 ms here in page faults, the blocks 0.5 ms
    inside = np.empty(n, bool)
    for a in range(0, n, _HULL_BLOCK):
        rows = slice(a, a + _HULL_BLOCK)
        inside[rows] = np.all(pts[rows] @ normals.T - offsets < -1e-7 * span, axis=1)
    inside[ext] = False
    return np.flatnonzero(~inside)


HULL_LIMIT = 200_000
"""Most vertices whose convex hull :func:`support_points` computes (above it, every vertex is kept)."""


def support_points(mesh, convex_hull: Callable[[np.ndarray], np.ndarray]) -> tuple[np.ndarray, np.ndarray, int]:
    """``(points, centroid, count)``: the vertices of the convex hull of the mesh's used vertices (mesh
    coordinates), the centroid of all of them and their number.  Cached per mesh by the technique.

    Every figure the slots and footprints take from the casters is an extreme of an affine or
    linear-fractional function of the points (windows, near and far, boxes), and those extremes lie on
    hull vertices, so the hull gives the same slots as every vertex for a fraction of the work (the
    bunny: 1,475 of 34,834).

    ``convex_hull(points)`` returns the indices of the hull's vertices (the technique passes
    ``bmesh``'s; it may raise ``RuntimeError``/``ValueError``, then every vertex is kept).  A degenerate
    set (flat, a line) or one over :data:`HULL_LIMIT` keeps every vertex."""
    used = np.unique(mesh.triangles)
    pts = np.asarray(mesh.positions, np.float64)[used]
    if len(pts) == 0:
        return pts.reshape(0, 3), np.zeros(3), 0
    keep = pts
    if 8 <= len(pts) <= HULL_LIMIT and np.all(np.isfinite(pts)):
        try:
            cand = hull_candidates(pts)
            idx = cand[np.asarray(convex_hull(pts[cand]), np.int64)]
        except (RuntimeError, ValueError):
            idx = np.zeros(0, np.int64)
        hull = pts[idx] if len(idx) >= 4 else pts
        # the hull must keep the box (a degenerate set can lose points): else every vertex
        if np.array_equal(hull.min(axis=0), pts.min(axis=0)) and np.array_equal(hull.max(axis=0), pts.max(axis=0)):
            keep = hull
    return keep, pts.mean(axis=0), len(pts)


def world_support(scene, support) -> dict:
    """Per object (``id(obj)``): its support points in world space; ``support(mesh)`` gives
    :func:`support_points` (cached)."""
    out = {}
    for obj in scene.objects:
        pts = support(obj.mesh)[0]
        if obj.instances is not None:  # every instance's points (its box corners when that is fewer)
            out[id(obj)] = _instance_support(obj, pts)
            continue
        m = np.asarray(obj.matrix, np.float64)
        out[id(obj)] = pts @ m[:3, :3].T + m[:3, 3]
    return out


INSTANCE_POINTS = 200_000
"""Most support points of an instanced object (count x hull vertices) kept exact; above, each instance's
transformed mesh box stands for it (its hull holds the mesh: a looser window, never a missed caster)."""


def _instance_support(obj, pts) -> np.ndarray:
    """:func:`world_support`'s entry of an instanced object: every instance's support points."""
    from ...core.instances import instance_boxes

    m = obj.instances
    if len(pts) * len(m) > INSTANCE_POINTS and len(pts) > 8:
        world = instance_boxes(obj).reshape(-1, 3)
    else:
        world = (np.einsum("nij,kj->nki", m[:, :3, :3], pts) + m[:, None, :3, 3]).reshape(-1, 3)
    return world


def _caster_points(objs: list, world: dict | None) -> list:
    return [world[id(o)] for o in objs] if world is not None else [o.world_positions() for o in objs]


def scene_box(scene, world: dict | None) -> tuple[np.ndarray, np.ndarray]:
    """The scene's world bounds (floor included), from the support points when ``world`` has them (the
    hull keeps every box, so the bounds are the same)."""
    if world:
        every = np.concatenate(list(world.values()))
        return every.min(axis=0), every.max(axis=0)
    return scene.world_bounds(include_floor=True)


SCREEN_TEXELS_PER_PIXEL = 2.0
"""``resolution`` 'screen': map texels across the casters per pixel they span on screen (2: a texel is
at most half a pixel where the shadow falls, and a grazing receiver that stretches it twice still gets
one per pixel)."""
SCREEN_SIZE_STEP = 256
"""Screen-matched map sizes are rounded up to a multiple of this."""


def screen_map_size(scene, view, light_casters: list, limit: int, world: dict | None = None) -> int:
    """The map resolution that gives the casters :data:`SCREEN_TEXELS_PER_PIXEL` texels per pixel of
    their extent on screen (the larger of width and height, unclipped: a close-up gets finer maps),
    rounded up to :data:`SCREEN_SIZE_STEP`, between ``MIN_SIZE`` and ``limit``.

    Slots are fitted to the casters, so texels across a slot ~ texels across the casters.  A caster
    behind the camera plane (unbounded extent) or none at all gives ``limit``."""
    pts = _caster_points(light_casters, world)
    if not pts:
        return limit
    p = np.concatenate(pts)
    lo, hi = p.min(axis=0), p.max(axis=0)
    corners = np.c_[box_corners(lo, hi), np.ones(8)]
    clip = corners @ (np.asarray(view.proj_matrix, np.float64) @ np.asarray(view.view_matrix, np.float64)).T
    if not np.all(np.isfinite(clip)) or np.any(clip[:, 3] <= 1e-9 * max(1.0, float(np.abs(clip[:, 3]).max()))):
        return limit
    ndc = clip[:, :2] / clip[:, 3:4]
    extent = float(np.max((ndc.max(axis=0) - ndc.min(axis=0)) * 0.5 * np.array([view.width, view.height])))
    size = int(math.ceil(SCREEN_TEXELS_PER_PIXEL * extent / SCREEN_SIZE_STEP)) * SCREEN_SIZE_STEP
    return int(min(max(size, MIN_SIZE), limit))


def shadow_footprint(light, casters: list, slots: list, scene, view, reach_texels: float, world: dict | None = None):
    """The pixels where ``light``'s shadows can fall, ``(x, y, width, height)`` in window coordinates
    (origin bottom left), or None for the whole view; ``(0, 0, 0, 0)`` when it casts none.

    A receiver can be shadowed (or filtered against a shadowed texel) only inside the shadow of the
    casters' box, padded by the filter's reach (``reach_texels`` texels at the farthest caster: a
    perspective slot's texels grow with distance as fast as the shadow cone does).  Within the
    scene's box, that shadow lies in the convex hull of the padded box's corners and their central
    (sun: parallel) projections onto a plane beyond the scene, perpendicular to the light's axis;
    its projection's bounding rectangle, plus two pixels, is the footprint.  Conservative: a light
    inside or beside the box, or a hull point behind the camera, gives the whole view."""
    used = [s for s in slots if s is not None]
    if not casters or not used:
        return (0, 0, 0, 0)
    pts = np.concatenate(_caster_points(casters, world))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    if light.type == "sun":
        u = np.asarray(light.direction, np.float64)
        u = u / max(float(np.linalg.norm(u)), 1e-30)
        far = 0.0
    else:
        far = float(np.max(np.linalg.norm(pts - np.asarray(light.position, np.float64), axis=1)))
    texel = max(s.texel_const + s.texel_per_dist * far for s in used)
    pad = reach_texels * texel
    lo, hi = lo - pad, hi + pad
    box = box_corners(lo, hi)
    s_lo, s_hi = scene_box(scene, world)
    world = box_corners(np.minimum(s_lo, lo), np.maximum(s_hi, hi))
    if light.type == "sun":
        plane = float(np.max(world @ u)) * 1.01 + 1e-6
        proj = box + (plane - box @ u)[:, None] * u
    else:
        eye = np.asarray(light.position, np.float64)
        axis = box.mean(axis=0) - eye
        axis /= max(float(np.linalg.norm(axis)), 1e-30)
        depth = (box - eye) @ axis
        if float(depth.min()) <= 1e-6 * float(np.linalg.norm(hi - lo)):
            return None  # the light is inside or beside the casters' box
        plane = float(np.max((world - eye) @ axis)) * 1.01
        proj = eye + (box - eye) * (plane / depth)[:, None]
    hull = np.vstack([box, proj])
    clip = np.c_[hull, np.ones(len(hull))] @ (np.asarray(view.proj_matrix) @ np.asarray(view.view_matrix)).T
    if not np.all(np.isfinite(clip)) or np.any(clip[:, 3] <= 1e-9):
        return None
    ndc = clip[:, :2] / clip[:, 3:4]
    size = np.array([view.width, view.height], np.float64)
    a = np.clip(np.floor((ndc.min(axis=0) * 0.5 + 0.5) * size) - 2, 0, size).astype(int)
    b = np.clip(np.ceil((ndc.max(axis=0) * 0.5 + 0.5) * size) + 2, 0, size).astype(int)
    if np.any(b <= a):
        return (0, 0, 0, 0)
    return (int(a[0]), int(a[1]), int(b[0] - a[0]), int(b[1] - a[1]))


def union_rect(rects: list, width: int, height: int):
    """The bounding rectangle of ``rects`` (None: the whole view), None if that is the whole view."""
    if any(r is None for r in rects):
        return None
    boxes = [r for r in rects if r[2] > 0 and r[3] > 0]
    if not boxes:
        return (0, 0, 0, 0)
    x0, y0 = min(r[0] for r in boxes), min(r[1] for r in boxes)
    x1, y1 = max(r[0] + r[2] for r in boxes), max(r[1] + r[3] for r in boxes)
    if (x0, y0, x1, y1) == (0, 0, width, height):
        return None
    return (x0, y0, x1 - x0, y1 - y0)


def light_below_plane(light, obj) -> bool:
    """Whether ``light`` is on the back side of a planar object (the floor), so the plane can occlude."""
    normal = obj.matrix[:3, :3] @ np.array([0.0, 0.0, 1.0])
    origin = obj.matrix[:3, 3]
    if light.type == "sun":
        return float(np.dot(-light.direction, normal)) < 0.0
    return float(np.dot(light.position - origin, normal)) < 0.0


def light_casters(scene, light) -> list:
    """The objects that cast shadows of ``light``: every object, the floor only from below."""
    return [o for o in scene.objects if not o.is_floor or light_below_plane(light, o)]


def light_size(settings: dict, index: int) -> int:
    """Map resolution of light ``index``: its ``light_sizes`` entry, else ``size`` (at most ``size_limit``)."""
    sizes = settings.get("light_sizes") or []
    size = sizes[index] if index < len(sizes) and sizes[index] is not None else settings["size"]
    return min(size, settings["size_limit"]) if "size_limit" in settings else size


def plan_slots(scene, settings: dict, world: dict, view=None, memo=None) -> tuple[list, list, list]:
    """Slots of every light: ``(layouts, slots_per_light, casters_per_light)``, layers numbered in order.

    ``world`` is :func:`world_support` of the scene; with the ``view``, a sun over a scene large
    for what the view sees gets cascades (:func:`sun_cascades`, layout ``"cascade"``); a light large
    for its distance gets maps from points of its shape (:func:`sample_slots`, layout ``"samples"``).
    ``memo``: the caller's :class:`.memo.SlotMemo` (each light's :func:`light_slots` kept between plans)."""
    if memo is not None:
        memo.round()
    slots_of = light_slots if memo is None else memo.light_slots
    margin = margin_texels(settings["filter"])
    receivers = box_corners(*scene_box(scene, world))
    points = world
    layouts, slots, casters = [], [], []
    layer = 0
    for li, light in enumerate(scene.lights):
        size = light_size(settings, li)
        objs = light_casters(scene, light) if light.cast_shadow else []  # no slot: the composite ignores it
        pts = np.concatenate([points[id(o)] for o in objs]) if objs else np.zeros((0, 3))
        layout, light_slots_ = slots_of(light, pts, receivers, size, margin, scene.radius)
        sampled, held = None, objs
        if _large_for_its_distance(light, pts, settings.get("light_samples", 1)):
            held = [o for o in objs if not _plane_faces(points[id(o)], light)]  # a floor shadows only behind it
            held_pts = np.concatenate([points[id(o)] for o in held]) if held else np.zeros((0, 3))
            samples = settings.get("light_samples", 1)
            sampled = sample_slots(light, held_pts, receivers, size, margin, scene.radius, samples) if held else None
            if sampled is not None and layer + len(sampled) > SAMPLE_LAYER_BUDGET:
                sampled = None  # the layers are spent: this light's maps from its centre
        if sampled is not None:
            layout, light_slots_, objs = "samples", sampled, held
        elif light.type == "sun" and len(pts) and view is not None:
            cascaded = sun_cascades(light, light_slots_[0], pts, receivers, size, margin, view, settings)
            if cascaded is not None:
                layout, light_slots_ = "cascade", cascaded
        for s in light_slots_:
            if s is not None:
                s.layer = layer
                layer += 1
        layouts.append(layout)
        slots.append(light_slots_)
        casters.append(objs)
    return layouts, slots, casters
