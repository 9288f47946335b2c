"""Shadow maps: one depth texture array for every light, filtered lookups from the G-buffer.

Per frame:

1. **Light slots** (numpy, :func:`light_slots`).  A sun gets one orthographic slot, fitted
   tightly around the shadow casters as seen along its direction; a spot light (cone up to
   120 degrees) one perspective slot whose window is the cone narrowed to the casters; a
   point light (or a wider spot) up to six cube faces, each narrowed to the casters it sees,
   and faces that see no caster get no layer at all.  Every window is square and padded by
   the filter's reach, so a kernel never runs off the map next to a caster.  The floor of
   the scene is a caster only for a light below its plane (a plane cannot shadow anything
   on the side the light is on), so it costs no texels and can have no acne.
2. **Depth pass**: one ``DEPTH_COMPONENT32F`` 2D texture array, one framebuffer per layer;
   the casters are drawn into each slot storing *linear* distance along the slot axis
   (uniform precision from near to far).  Optional front-face culling for closed meshes.
   When nothing the maps depend on changed since the last frame the pass is skipped.
3. **Visibility pass**: one full-screen draw per light reads the G-buffer position and normal
   and writes one layer of an ``R16F`` texture array (1 = lit), the technique's result.
   Filters: ``hard``, ``pcf`` (N x N), ``poisson`` (rotated Poisson disc) and ``pcss``
   (soft shadows from the light's ``radius``).  Bias: normal offset, an exact receiver-plane
   depth per tap, and a constant + slope-scaled remainder, all measured in texels of the map
   at the receiver (see ``gpu_shaders/shadow_map/visibility_frag.glsl``).

GPU resources: the depth and visibility arrays and their framebuffers live on this
technique instance (rebuilt only when size or layer count change), caster batches in the
renderer's :class:`~shadow_addon.core.resources.Resources` keyed by mesh content.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import bpy  # noqa: F401  (Blender first: gpu and mathutils exist only once it is loaded)
import gpu
import mathutils
import numpy as np

from ..core import compat, gpu_util
from ..core.settings import Setting
from ..core.view import look_at, orthographic
from .technique import Technique, TechniqueResult

FILTERS = ("hard", "pcf", "poisson", "pcss")
FILTER_CODE = {name: i for i, name in enumerate(FILTERS)}
MIN_SIZE, MAX_SIZE = 512, 8192
MAX_KERNEL = 15
MAX_SLOTS = 128
"""Shadow-map layers one frame may use (the slot uniform block is sized for this many)."""
CUBE_SPOT_ANGLE = math.radians(120.0)
"""Spot cones wider than this use cube faces like a point light (one frustum would smear texels)."""
PCSS_MAX_RADIUS = 64
"""Texels a PCSS search or filter may reach (the shader gets it as a define of the same name).

64 lets a 2048 map draw the penumbra of a light of 0.3 bounding radii (16, the earlier reach,
cut penumbrae to a quarter to a half of their width: penumbra MAE 0.13-0.19 against 0.05-0.09)."""
LAYOUT_CODE = {"single": 0, "cube": 1}
"""How a light's slots are laid out, as ``LightSlots.slot_layout`` stores it (shader: LAYOUT_* defines)."""
NEAR_EPS = 1e-3
"""Closest a caster may come to a light before a slot stops narrowing its window (bounding radii)."""
VISIBILITY_ARRAYS_KEPT = 4
"""Visibility arrays kept for different frame sizes (viewports of several sizes redraw in turn)."""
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

SLOT_FLOATS = 28  # mat4 view_proj, vec4 axis, 4 floats of depth range and layer, 4 of texel size
SLOT_BLOCK_GLSL = f"""
#define MAX_SLOTS {MAX_SLOTS}
struct SlotData {{
  mat4 view_proj;        /* world -> clip of this slot's whole layer */
  vec4 axis;             /* distance along the slot axis: dot(axis.xyz, p) + axis.w */
  float near;            /* distance stored as depth 0 */
  float inv_range;       /* 1 / (far - near): the far distance stores depth 1 */
  float perspective;     /* 1 perspective (spot, cube face), 0 orthographic (sun) */
  float layer;           /* layer of the depth array */
  float texel_const;     /* world size of a texel: texel_const + texel_per_dist * distance */
  float texel_per_dist;
  float _pad0;
  float _pad1;
}};
struct LightSlots {{
  ivec4 faces_xy;        /* slots of the +X -X +Y -Y cube faces; a single slot is faces_xy.x (-1 = none) */
  ivec2 faces_z;         /* slots of the +Z -Z cube faces (-1 = none) */
  int slot_layout;       /* LAYOUT_SINGLE or LAYOUT_CUBE */
  int _pad;
}};
struct ShadowBlock {{
  SlotData slots[MAX_SLOTS];
  LightSlots lights[MAX_LIGHTS];
}};
"""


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


def light_slots(
    light, casters: np.ndarray, receivers: np.ndarray, size: int, margin: int, radius: float, centre=None
) -> tuple:
    """The slots of one light: ``(layout, [Slot | None, ...])``.

    ``casters`` are world points whose hull holds every shadow caster (mesh vertices),
    ``receivers`` the corners of the whole scene's bounds (they only extend the far plane).
    ``layout`` is ``"single"`` (one slot) or ``"cube"`` (six faces, ``None`` where empty).
    ``centre`` is the casters' centroid (the sun's view origin; default: the mean of ``casters``).
    """
    if len(casters) == 0:
        return ("single", [None])
    if light.type == "sun":
        d = light.direction
        centre = casters.mean(axis=0) if centre is None else np.asarray(centre, np.float64)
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


HULL_LIMIT = 200_000
"""Most vertices whose convex hull :func:`support_points` computes (above it, every vertex is kept)."""


def support_points(mesh) -> tuple[np.ndarray, np.ndarray, int]:
    """``(points, centroid, count)``: the vertices of the convex hull of the mesh's used vertices (mesh
    coordinates), the centroid of all of them and their number.  Cached per mesh by the technique.

    Every figure the slots and footprints take from the casters is an extreme of an affine or
    linear-fractional function of the points (windows, near and far, boxes), and those extremes lie on
    hull vertices, so the hull gives the same slots as every vertex for a fraction of the work (the
    bunny: 1,475 of 34,834); the centroid keeps the sun's view origin where it was.  ``bmesh``'s
    convex hull; a degenerate set (flat, a line) or one over :data:`HULL_LIMIT` keeps every vertex."""
    used = np.unique(mesh.triangles)
    pts = np.asarray(mesh.positions, np.float64)[used]
    if len(pts) == 0:
        return pts.reshape(0, 3), np.zeros(3), 0
    keep = pts
    if 8 <= len(pts) <= HULL_LIMIT and np.all(np.isfinite(pts)):
        import bmesh
        import bpy  # noqa: F401

        bm = bmesh.new()
        try:
            for p in pts.tolist():
                bm.verts.new(p)
            bm.verts.index_update()
            out = bmesh.ops.convex_hull(bm, input=list(bm.verts))
            idx = np.array(sorted({v.index for v in out["geom"] if isinstance(v, bmesh.types.BMVert)}), np.int64)
        except (RuntimeError, ValueError):
            idx = np.zeros(0, np.int64)
        finally:
            bm.free()
        hull = pts[idx] if len(idx) >= 4 else pts
        # the hull must keep the box (a degenerate set can lose points): else every vertex
        if np.array_equal(hull.min(axis=0), pts.min(axis=0)) and np.array_equal(hull.max(axis=0), pts.max(axis=0)):
            keep = hull
    return keep, pts.mean(axis=0), len(pts)


def world_support(scene, support) -> dict:
    """Per object (``id(obj)``): its support points in world space, their source's world centroid and
    vertex count; ``support(mesh)`` gives :func:`support_points` (cached)."""
    out = {}
    for obj in scene.objects:
        pts, centroid, count = support(obj.mesh)
        m = np.asarray(obj.matrix, np.float64)
        out[id(obj)] = (pts @ m[:3, :3].T + m[:3, 3], centroid @ m[:3, :3].T + m[:3, 3], count)
    return out


def _caster_points(objs: list, world: dict | None) -> list:
    return [world[id(o)][0] for o in objs] if world is not None else [o.world_positions() for o in objs]


def box_corners(lo, hi) -> np.ndarray:
    """The 8 corners (8, 3) of the axis-aligned box from ``lo`` to ``hi``."""
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], np.float64)


def scene_box(scene, world: dict | None) -> tuple[np.ndarray, np.ndarray]:
    """The scene's world bounds (floor included), from the support points when ``world`` has them (the
    hull keeps every box, so the bounds are the same)."""
    if world:
        every = np.concatenate([w[0] for w in world.values()])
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


def hole_caps(mesh) -> np.ndarray | None:
    """Triangles that close a mesh's holes, ``(K, 3, 3)`` in mesh coordinates, wound like the mesh;
    ``None`` when the mesh's back faces are never culled (mixed winding, an edge with more than two
    faces, holes that are not simple loops or not simple polygons in their own plane, or faces
    pointing inwards).  A closed mesh has no caps (``K = 0``).

    Each boundary loop is triangulated in its best-fitting plane, walking its edges the other way,
    so that the mesh and its caps form one closed surface wound one way.  Seen from a light outside
    that surface, the first surface along a ray faces the light; it is one of the mesh's own faces
    unless the ray enters through a cap facing the light.  So a depth pass that culls the faces
    turned away from the light stores the same depths as one that draws them all, as long as no
    cap facing the light is nearer than what it stored: :meth:`ShadowMap._depth_pass` draws those
    caps against the map to check, and draws the map again with every face when one shows."""
    tris = np.asarray(mesh.triangles, dtype=np.int64)
    if len(tris) == 0:
        return None
    n = int(mesh.positions.shape[0])
    a = tris.reshape(-1)
    b = tris[:, [1, 2, 0]].reshape(-1)
    keys = a * n + b
    if len(np.unique(keys)) != len(keys):  # a directed edge twice: mixed winding or a non-manifold edge
        return None
    open_ = ~np.isin(b * n + a, keys)
    starts, ends = a[open_], b[open_]
    caps = []
    if len(starts):
        if len(np.unique(starts)) != len(starts):  # two holes touching at a vertex
            return None
        following = dict(zip(starts.tolist(), ends.tolist()))
        seen = set()
        for v0 in starts.tolist():
            if v0 in seen:
                continue
            loop = [v0]
            seen.add(v0)
            v = following[v0]
            while v != v0:
                if v in seen or v not in following:
                    return None
                loop.append(v)
                seen.add(v)
                v = following[v]
            loop = loop[::-1]  # a cap walks the hole's edges the other way
            pts = mesh.positions[loop].astype(np.float64)
            normal = np.cross(pts, np.roll(pts, -1, axis=0)).sum(axis=0)  # Newell: the loop's plane
            if not np.linalg.norm(normal) > 0.0:
                return None
            normal /= np.linalg.norm(normal)
            u = np.cross(normal, (1.0, 0.0, 0.0) if abs(normal[0]) < 0.9 else (0.0, 1.0, 0.0))
            u /= np.linalg.norm(u)
            flat = np.stack([(pts - pts[0]) @ u, (pts - pts[0]) @ np.cross(normal, u)], axis=1)
            fan = _ear_clip(flat)
            if fan is None:
                return None
            caps.extend((loop[i], loop[j], loop[k]) for i, j, k in fan)
    cap_idx = np.array(caps, dtype=np.int64).reshape(-1, 3)
    p = mesh.positions[np.concatenate([tris, cap_idx])].astype(np.float64)
    volume = float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum()) / 6.0
    if not volume > 0.0:
        return None
    return mesh.positions[cap_idx].astype(np.float64)


def outside_bounds(light, obj) -> bool:
    """Whether a light lies outside the world box around an object's mesh box (then outside the mesh)."""
    if light.type == "sun":
        return True
    lo, hi = obj.mesh.positions.min(axis=0), obj.mesh.positions.max(axis=0)
    w = box_corners(lo, hi) @ obj.matrix[:3, :3].T + obj.matrix[:3, 3]
    lo, hi = w.min(axis=0), w.max(axis=0)
    pad = 1e-6 * max(float(np.max(hi - lo)), 1e-12)
    return not (np.all(light.position > lo - pad) and np.all(light.position < hi + pad))


def caps_facing(light, obj, caps: np.ndarray) -> np.ndarray:
    """The caps of ``obj`` (world coordinates, ``(K, 3, 3)``) that face ``light``."""
    m = obj.matrix
    w = caps @ m[:3, :3].T + m[:3, 3]
    normal = np.cross(w[:, 1] - w[:, 0], w[:, 2] - w[:, 0])
    if np.linalg.det(m[:3, :3]) < 0.0:  # a mirroring matrix turns the winding, not the outside
        normal = -normal
    to_light = -np.asarray(light.direction)[None, :] if light.type == "sun" else light.position - w[:, 0]
    return w[np.einsum("ij,ij->i", normal, to_light) >= 0.0]


DEPTH_PUSH_CONSTANTS = (
    ("MAT4", "mvp"),  # raw mesh coordinates -> clip of the slot (model matrix included)
    ("VEC4", "axis"),  # distance along the slot axis of a raw mesh point: dot(xyz, p) + w
    ("FLOAT", "depth_near"),  # slot distance stored as depth 0
    ("FLOAT", "depth_inv_range"),  # 1 / (far - near): the slot's far distance stores 1
)
"""The depth pass's per-caster settings, one push constant each."""


def depth_shader() -> gpu.types.GPUShader:
    def build():
        info = gpu.types.GPUShaderCreateInfo()
        for pc in DEPTH_PUSH_CONSTANTS:
            info.push_constant(*pc)
        info.vertex_in(0, "VEC3", "pos")
        info.vertex_out(gpu_util.interface("sm_depth_iface", ("smooth", "FLOAT", "lin_depth")))
        compat.depth_write(info, "ANY")
        info.fragment_out(0, "VEC4", "out_unused")
        info.vertex_source(gpu_util.shader_source("shadow_map/depth_vert.glsl"))
        info.fragment_source(gpu_util.shader_source("shadow_map/depth_frag.glsl"))
        return info

    return gpu_util.cached_shader("shadow_map_depth", build)


VISIBILITY_PUSH_CONSTANTS = (
    ("INT", "light_index"),  # the light drawn: index into light_data.lights and its visibility layer
    ("INT", "kernel"),  # filter width in texels: PCF N x N, Poisson disc diameter, PCSS least diameter
    ("INT", "map_size"),  # texels across one layer of the depth array
    ("FLOAT", "bias_constant"),  # constant depth bias, texels along the light axis
    ("FLOAT", "bias_slope"),  # slope-scaled depth bias, texels per tan(angle between normal and light)
    ("FLOAT", "normal_offset"),  # lookup point moved off the surface along the normal, texels
)
"""The visibility pass's settings, one push constant each (24 bytes).  The one-pass shader
names its first one ``light_first``: the first of the lights its draw evaluates."""

PASS_LIGHTS = 6
"""Most lights one draw of the one-pass visibility shader evaluates (one colour output each)."""

SLOT_FRAME_FLOATS = 8  # vec4 right (xyz, w = texels per unit), vec4 up (xyz, w unused)
SLOT_FRAME_GLSL = """
struct SlotFrame {
  vec4 right; /* xyz: the slot view's x axis (world); w: texels per unit of view x (orthographic)
                 or of view x / distance (perspective) */
  vec4 up;    /* xyz: the slot view's y axis (world); w: unused */
};
struct SlotFrameBlock {
  SlotFrame frames[MAX_SLOTS];
  ivec4 footprint[MAX_LIGHTS]; /* per light: x, y, width, height (pixels) where its shadows can fall */
};
"""


def visibility_push_constants(filter_name: str, one_pass: bool = False) -> tuple:
    """The settings one filter's shader declares: ``hard`` takes one tap and has no ``kernel``."""
    pcs = tuple(pc for pc in VISIBILITY_PUSH_CONSTANTS if not (filter_name == "hard" and pc[1] == "kernel"))
    if one_pass:
        pcs = tuple(("INT", "light_first") if pc[1] == "light_index" else pc for pc in pcs)
    return pcs


def visibility_defines(filter_name: str) -> dict:
    """Defines of the visibility shader: its FILTER, and every constant Python shares with it."""
    defines = {"FILTER": FILTER_CODE[filter_name], "PCSS_MAX_RADIUS": float(PCSS_MAX_RADIUS)}
    defines.update({f"FILTER_{name.upper()}": code for name, code in FILTER_CODE.items()})
    defines.update({f"LAYOUT_{name.upper()}": code for name, code in LAYOUT_CODE.items()})
    return defines


def visibility_shader(filter_name: str) -> gpu.types.GPUShader:
    """The per-light visibility shader of one filter (compiled per filter: see the shader's FILTER define)."""
    return gpu_util.fullscreen_shader(
        f"shadow_map_visibility_{filter_name}",
        ("shadow_map/visibility_lib.glsl", "shadow_map/visibility_frag.glsl"),
        defines=visibility_defines(filter_name),
        typedefs=[gpu_util.LIGHT_BLOCK_GLSL, SLOT_BLOCK_GLSL],
        uniform_bufs=[("LightBlock", "light_data"), ("ShadowBlock", "shadow_data")],
        push_constants=visibility_push_constants(filter_name),
        samplers=[("FLOAT_2D", "g_position"), ("FLOAT_2D", "g_normal"), ("DEPTH_2D_ARRAY", "shadow_depth")],
        outputs=[("FLOAT", "out_vis")],
    )


def fused_visibility_shader(filter_name: str, lights: int) -> gpu.types.GPUShader:
    """The one-pass visibility shader of one filter for ``lights`` lights (1..PASS_LIGHTS outputs)."""
    defines = visibility_defines(filter_name) | {"PASS_LIGHTS": lights}
    return gpu_util.fullscreen_shader(
        f"shadow_map_visibility_fused_{filter_name}_{lights}",
        ("shadow_map/visibility_lib.glsl", "shadow_map/visibility_fused_frag.glsl"),
        defines=defines,
        typedefs=[gpu_util.LIGHT_BLOCK_GLSL, SLOT_BLOCK_GLSL, SLOT_FRAME_GLSL],
        uniform_bufs=[("LightBlock", "light_data"), ("ShadowBlock", "shadow_data"), ("SlotFrameBlock", "slot_frames")],
        push_constants=visibility_push_constants(filter_name, one_pass=True),
        samplers=[("FLOAT_2D", "g_position"), ("FLOAT_2D", "g_normal"), ("DEPTH_2D_ARRAY", "shadow_depth")],
        outputs=[("FLOAT", f"out_vis{i}") for i in range(lights)],
    )


CHUNK_TRIANGLES = 1024
"""Triangles per chunk of a caster batch: a slot draws the chunks whose bounds its frustum can hold."""
CHUNK_GRID = 32
"""Cells along each axis of the grid whose Morton order sorts the triangles before chunking (a power of 2)."""


def chunk_ranges(bounds: np.ndarray, mvp: np.ndarray) -> list:
    """``[(first triangle, triangles), ...]`` of the chunks whose box (mesh coordinates) is not
    wholly outside one plane of the clip volume of ``mvp`` (consecutive chunks merged)."""
    lo, hi = bounds[:, 0], bounds[:, 1]
    corners = np.stack(
        [
            np.stack([(hi if i & 1 else lo)[:, 0], (hi if i & 2 else lo)[:, 1], (hi if i & 4 else lo)[:, 2]], axis=1)
            for i in range(8)
        ],
        axis=1,
    )  # (C, 8, 3)
    clip = corners @ mvp[:3, :3].T + mvp[:3, 3]  # x, y, z
    w = corners @ mvp[3, :3] + mvp[3, 3]
    outside = np.zeros(len(bounds), bool)
    for axis in range(3):
        outside |= np.all(clip[..., axis] > w, axis=1) | np.all(clip[..., axis] < -w, axis=1)
    ranges = []
    for c in np.flatnonzero(~outside):
        if ranges and ranges[-1][0] + ranges[-1][1] == c * CHUNK_TRIANGLES:
            ranges[-1][1] += CHUNK_TRIANGLES
        else:
            ranges.append([c * CHUNK_TRIANGLES, CHUNK_TRIANGLES])
    return ranges


def copy_shader() -> gpu.types.GPUShader:
    """Copies one R16F screen image into the bound target (a layer of the visibility array)."""
    return gpu_util.fullscreen_shader(
        "shadow_map_copy",
        "shadow_map/copy_frag.glsl",
        samplers=[("FLOAT_2D", "source")],
        outputs=[("FLOAT", "out_vis")],
    )


FILTER_MAX_REACH = 16
"""Texels the PCF and Poisson filters may reach (their largest kernel, 15, reaches 8.5)."""


def margin_texels(filter_name: str) -> int:
    """Padding of every slot window (texels): the filter's reach plus the bilinear footprint.

    PCSS reaches ``PCSS_MAX_RADIUS`` texels (wide penumbrae of large lights need it); the other
    filters share one smaller margin, so switching between them or changing the kernel re-runs
    only the visibility pass."""
    return (PCSS_MAX_RADIUS if filter_name == "pcss" else FILTER_MAX_REACH) + 2


class ShadowMap(Technique):
    """Shadow maps for sun, spot and point lights (see the module docstring)."""

    name = "shadow-map"
    kind = "shadow"
    cli_title = "shadow-map"
    SETTINGS = (
        Setting(
            "size",
            2048,
            "shadow map resolution",
            min=MIN_SIZE,
            max=MAX_SIZE,
            flag="--sm-size",
            unit="texels",
            trades="Larger maps: finer shadow edges, more memory and depth-pass time",
        ),
        Setting(
            "filter",
            "pcf",
            "shadow map filter",
            choices=FILTERS,
            flag="--sm-filter",
            trades="Wider filters: softer, less aliased edges at more texture taps per pixel",
        ),
        Setting(
            "kernel",
            5,
            "filter width in texels: PCF N x N, Poisson disc diameter",
            min=1,
            max=MAX_KERNEL,
            flag="--sm-kernel",
            trades="Bigger kernel: smoother penumbra, cost grows with its square",
        ),
        Setting(
            "bias_constant",
            0.5,
            "constant depth bias",
            min=0.0,
            max=100.0,
            unit="texels",
            flag="--sm-bias-constant",
            trades="More bias: less shadow acne, but shadows detach from contacts (peter-panning)",
        ),
        Setting(
            "bias_slope",
            0.5,
            "slope-scaled depth bias, per unit of the surface's slope (tangent)",
            min=0.0,
            max=100.0,
            unit="texels",
            flag="--sm-bias-slope",
            trades="More slope bias: less acne on grazing surfaces, more peter-panning there",
        ),
        Setting(
            "normal_offset",
            1.0,
            "lookup offset along the normal",
            min=0.0,
            max=100.0,
            unit="texels",
            flag="--sm-normal-offset",
            trades="More offset: less acne, thin shadows shrink",
        ),
        Setting(
            "cull_front",
            False,
            "cull front faces of closed meshes in the depth pass",
            flag="--sm-cull-front",
            trades="Closed meshes: removes acne on lit faces; wrong on open meshes",
        ),
        Setting(
            "reuse_depth",
            True,
            "keep the lights' depth maps while nothing that casts shadows moved",
            trades="Faster redraws, the same image (benchmarks turn it off to time the depth pass)",
        ),
        Setting(
            "depth_culling",
            True,
            "depth pass: skip triangle chunks outside a slot's frustum, cull faces turned away from the light "
            "where the maps stay the same",
            trades="On: less depth-pass time (about half on meshes whose back faces it culls: closed ones, or "
            "holes facing away from the light), the same maps; off: every face of every caster in every slot",
        ),
        Setting(
            "one_pass",
            True,
            "evaluate every light in one full-screen pass (up to 6 per draw), PCF by textureGather",
            trades="Off: the original draw per light with per-texel taps; the same shadows within rounding, "
            "several times the visibility-pass time",
        ),
        Setting(
            "scissor",
            True,
            "one-pass visibility: only the pixels where the lights' shadows can fall (the casters' shadow "
            "within the scene's box, on screen); the rest reads lit",
            trades="The same shadows; off: every pixel runs the lookup (the composite ignores the extra work)",
        ),
        Setting(
            "resolution",
            "screen",
            "map resolution: 'screen' (fine enough for the view: about 2 texels per pixel of the casters on "
            "screen, at most size) or 'fixed' (size)",
            choices=("screen", "fixed"),
            flag="--sm-resolution",
            trades="screen: smaller maps where the casters are small on screen (less depth-pass time; a 1024 "
            "map doubles the tiny mismatch of a 2048 one); fixed: every map is size texels",
        ),
        Setting(
            "light_sizes",
            None,
            "map resolution per light (empty entries take size)",
            kind="int_list",
            min=MIN_SIZE,
            max=MAX_SIZE,
            trades="Smaller maps for minor lights: less depth-pass time",
        ),
    )
    """``size`` is the map resolution of every light; ``light_sizes`` (a list, one entry per light,
    ``None`` entries take ``size``) overrides it per light: the array is as large as the largest,
    a smaller light draws into the centred square of its layer.  ``reuse_depth`` skips the depth
    passes when nothing they depend on changed (benchmarks turn it off to time them)."""

    def __init__(self, renderer):
        super().__init__(renderer)
        self._depth = None  # (size, layers, texture, [framebuffers])
        self._vis = OrderedDict()  # (width, height, layers) -> (texture, [framebuffers]), most recent last
        self._fused = {}  # (width, height, layers) -> [(first, count, framebuffer, [scratch textures])]
        self._ubo = None
        self._ubo_bytes = None
        self._frame_ubo = None
        self._frame_ubo_bytes = None
        self._depth_key = None
        self.counters = {
            "depth_arrays_built": 0,
            "visibility_arrays_built": 0,
            "depth_passes": 0,
            "depth_reused": 0,
            "depth_redrawn": 0,
        }
        self._cap_target = None  # (size, R8 texture, {layer: framebuffer}) of the hole check
        self._depth_culling = None  # the face culling the maps were drawn with

    # -- GPU resources ----------------------------------------------------------------------------
    def _depth_array(self, size: int, layers: int):
        if self._depth is None or self._depth[0] != size or self._depth[1] != layers:
            tex = gpu_util.new_texture((size, size), "shadow maps", layers=layers, format="DEPTH_COMPONENT32F")
            fbs = [gpu.types.GPUFrameBuffer(depth_slot=compat.layer_attachment(tex, i)) for i in range(layers)]
            self._depth = (size, layers, tex, fbs)
            self._depth_key = self._cap_target = None
            self.counters["depth_arrays_built"] += 1
        return self._depth[2], self._depth[3]

    def _visibility_array(self, width: int, height: int, layers: int):
        """The visibility array of a frame size; a few sizes are kept (several viewports draw in turn)."""
        key = (width, height, layers)
        item = self._vis.get(key)
        if item is None:
            tex = gpu_util.new_texture((width, height), "shadow-map visibility", layers=layers, format="R16F")
            fbs = [gpu.types.GPUFrameBuffer(color_slots=compat.layer_attachment(tex, i)) for i in range(layers)]
            item = self._vis[key] = (tex, fbs)
            self.counters["visibility_arrays_built"] += 1
            while len(self._vis) > VISIBILITY_ARRAYS_KEPT:
                self._fused.pop(self._vis.popitem(last=False)[0], None)
        self._vis.move_to_end(key)
        return item

    def _fused_targets(self, width: int, height: int, layers: int) -> list:
        """The one-pass draws of a frame size: ``(first light, lights, framebuffer, scratch images)``.

        A draw's first light writes its layer of the visibility array; the others write images
        of their own, copied into their layers after (Blender attaches a texture to one colour
        slot of a framebuffer only).  Built with the visibility array, kept as long as it is."""
        key = (width, height, layers)
        draws = self._fused.get(key)
        if draws is None:
            tex, _ = self._visibility_array(width, height, layers)
            draws = []
            for first in range(0, layers, PASS_LIGHTS):
                count = min(PASS_LIGHTS, layers - first)
                scratch = [
                    gpu_util.new_texture((width, height), "shadow-map visibility (one pass)", format="R16F")
                    for _ in range(count - 1)
                ]
                fb = gpu.types.GPUFrameBuffer(color_slots=[compat.layer_attachment(tex, first)] + scratch)
                draws.append((first, count, fb, scratch))
            self._fused[key] = draws
        return draws

    def _slot_frame_ubo(self, data: bytes):
        if self._frame_ubo is None:
            self._frame_ubo = gpu.types.GPUUniformBuf(data)
        elif data != self._frame_ubo_bytes:
            self._frame_ubo.update(data)
        self._frame_ubo_bytes = data
        return self._frame_ubo

    def _slot_ubo(self, data: bytes):
        if self._ubo is None:
            self._ubo = gpu.types.GPUUniformBuf(data)
        elif data != self._ubo_bytes:
            self._ubo.update(data)
        self._ubo_bytes = data
        return self._ubo

    def _caster_batch(self, sh, mesh):
        """``(batch, chunk bounds (C, 2, 3), triangles)``: the mesh's triangles in spatial chunks of CHUNK_TRIANGLES
        (sorted by their cell on a grid), so a slot draws only the chunks its frustum can hold."""

        def build():
            from gpu_extras.batch import batch_for_shader

            tris = np.asarray(mesh.triangles)
            corners = mesh.positions[tris]  # (T, 3, 3)
            lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
            cells = np.clip(
                ((corners.mean(axis=1) - lo) / np.maximum(hi - lo, 1e-12) * CHUNK_GRID).astype(np.int64),
                0,
                CHUNK_GRID - 1,
            )
            code = np.zeros(len(tris), np.int64)  # Morton order: nearby cells, nearby chunks
            for bit in range(int(CHUNK_GRID).bit_length() - 1):
                for axis in range(3):
                    code |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
            order = np.argsort(code, kind="stable")
            tris, corners = tris[order], corners[order]
            starts = np.arange(0, len(tris), CHUNK_TRIANGLES)
            bounds = np.stack(
                [np.minimum.reduceat(corners.min(axis=1), starts), np.maximum.reduceat(corners.max(axis=1), starts)],
                axis=1,
            )
            batch = batch_for_shader(
                sh, "TRIS", {"pos": mesh.positions.astype(np.float32)}, indices=tris.astype(np.int32)
            )
            return batch, bounds, len(tris)

        return self.renderer.resources.cache("shadow_map_caster", mesh.key, build)

    def _caps(self, mesh):
        """:func:`hole_caps` of a mesh, once per mesh content (``None``: its back faces are never culled)."""
        return self.renderer.resources.cache("shadow_map_caps", mesh.key, lambda: [hole_caps(mesh)])[0]

    def free(self) -> None:
        self._depth = self._ubo = self._frame_ubo = self._cap_target = None
        self._vis.clear()
        self._fused.clear()
        self._ubo_bytes = self._frame_ubo_bytes = self._depth_key = None

    # -- the frame --------------------------------------------------------------------------------
    def support(self, mesh):
        """:func:`support_points` of a mesh, cached in the renderer's resources by content."""
        return self.renderer.resources.cache("shadow_map_support", mesh.key, lambda: support_points(mesh))

    def plan(self, scene, settings: dict, world: dict | None = None) -> tuple[list, list, list]:
        """Slots of every light: ``(layouts, slots_per_light, casters_per_light)`` (numpy only).

        ``world`` is :func:`world_support` of the scene (computed here if not given)."""
        margin = margin_texels(settings["filter"])
        world = world_support(scene, self.support) if world is None else world
        receivers = box_corners(*scene_box(scene, world))
        points = {k: w[0] for k, w in world.items()}
        layouts, slots, casters = [], [], []
        layer = 0
        for li, light in enumerate(scene.lights):
            size = self.light_size(settings, li)
            objs = [o for o in scene.objects if not o.is_floor or light_below_plane(light, o)]
            if not light.cast_shadow:
                objs = []  # no slot: the composite ignores this light's layer anyway
            pts = np.concatenate([points[id(o)] for o in objs]) if objs else np.zeros((0, 3))
            count = sum(world[id(o)][2] for o in objs)
            centre = sum(world[id(o)][1] * world[id(o)][2] for o in objs) / count if count else None
            layout, light_slots_ = light_slots(light, pts, receivers, size, margin, scene.radius, centre)
            for s in light_slots_:
                if s is not None:
                    s.layer = layer
                    layer += 1
            layouts.append(layout)
            slots.append(light_slots_)
            casters.append(objs)
        return layouts, slots, casters

    @staticmethod
    def light_size(settings: dict, index: int) -> int:
        """Map resolution of light ``index``: its ``light_sizes`` entry, else ``size``."""
        sizes = settings.get("light_sizes") or []
        size = sizes[index] if index < len(sizes) and sizes[index] is not None else settings["size"]
        return min(size, settings["size_limit"]) if "size_limit" in settings else size

    def run(self, ctx, settings: dict) -> TechniqueResult:
        scene = ctx.scene
        info = {"warnings": []}
        if not scene.lights:
            info.update(layers=0, map_size=settings["size"])
            return TechniqueResult(visibility=None, info=info)
        gpu_max = int(gpu.capabilities.max_texture_size_get())
        if len(settings.get("light_sizes") or []) > len(scene.lights):
            info["warnings"].append("shadow-map: more light_sizes than lights; the extra ones are ignored")
        world = world_support(scene, self.support)
        if settings["resolution"] == "screen":
            # each light without its own light_sizes entry: the size its casters need on this view
            given = list(settings.get("light_sizes") or [])
            sizes = []
            for i, light in enumerate(scene.lights):
                if i < len(given) and given[i] is not None:
                    sizes.append(given[i])
                    continue
                objs = [o for o in scene.objects if not o.is_floor or light_below_plane(light, o)]
                sizes.append(screen_map_size(scene, ctx.view, objs, settings["size"], world))
            settings = dict(settings, light_sizes=sizes)
        wanted = max(self.light_size(settings, i) for i in range(len(scene.lights)))
        if wanted > gpu_max:
            info["warnings"].append(f"shadow-map size {wanted} exceeds the GPU limit: clamped to {gpu_max}")
            settings = dict(settings, size_limit=gpu_max)
        size = min(wanted, gpu_max)
        layouts, slots, casters = self.plan(scene, settings, world)
        n_layers = sum(s is not None for ls in slots for s in ls)
        max_layers = int(gpu.capabilities.max_texture_layers_get())
        if n_layers > min(MAX_SLOTS, max_layers):
            raise ValueError(
                f"these lights need {n_layers} shadow-map layers, more than the {min(MAX_SLOTS, max_layers)} "
                "supported: use fewer point lights"
            )
        depth_tex, depth_fbs = self._depth_array(size, max(n_layers, 1))
        dsh = depth_shader()
        batches = {id(o): self._caster_batch(dsh, o.mesh) for objs in casters for o in objs}

        # face culling per light and caster: FRONT (cull_front, closed meshes), BACK where that
        # stores the same depths (depth_culling, see hole_caps), else NONE
        culling = []
        for light, objs in zip(scene.lights, casters):
            modes = []
            for o in objs:
                if settings["cull_front"] and not o.is_floor and o.mesh.report.closed:
                    modes.append("FRONT")
                elif (
                    settings["depth_culling"]
                    and not o.is_floor
                    and self._caps(o.mesh) is not None
                    and outside_bounds(light, o)
                ):
                    modes.append("BACK")
                else:
                    modes.append("NONE")
            culling.append(modes)

        # depth passes (skipped when the maps would come out the same)
        key = (
            size,
            tuple(map(tuple, culling)),
            tuple(
                (s.layer, s.resolution, s.view_proj.tobytes(), s.near, s.far)
                + tuple((o.mesh.key, o.matrix.tobytes()) for o in objs)
                for ls, objs in zip(slots, casters)
                for s in ls
                if s is not None
            ),
        )
        reused = settings["reuse_depth"] and key == self._depth_key
        if reused:
            self.counters["depth_reused"] += 1
            culling = self._depth_culling
        else:
            with ctx.timer.section("sm_depth", depth_fbs[0], depth=True):
                culling = self._depth_pass(
                    dsh, scene.lights, slots, casters, batches, depth_fbs, size, culling, settings["depth_culling"]
                )
            self._depth_culling = culling
            self._depth_key = key
            self.counters["depth_passes"] += 1
        # slot uniform block: SlotData records, then per light one LightSlots (2 x 4 ints: the
        # +X -X +Y -Y slots | +Z -Z slots, slot_layout, padding)
        data = np.zeros(MAX_SLOTS * SLOT_FLOATS, np.float32)
        frames = np.zeros(MAX_SLOTS * SLOT_FRAME_FLOATS, np.float32)
        faces = np.full((gpu_util.MAX_LIGHTS * 2, 4), -1, np.int32)
        index = 0
        for li, (layout, ls) in enumerate(zip(layouts, slots)):
            faces[2 * li + 1, 2:] = (LAYOUT_CODE[layout], 0)
            for fi, s in enumerate(ls):
                if s is None:
                    continue
                rec = data[index * SLOT_FLOATS : (index + 1) * SLOT_FLOATS]
                rec[:16] = gpu_util.mat_std140(s.lookup_matrix(size))
                rec[16:20] = s.axis
                rec[20:24] = (s.near, 1.0 / (s.far - s.near), 1.0 if s.perspective else 0.0, s.layer)
                rec[24:28] = (s.texel_const, s.texel_per_dist, 0.0, 0.0)
                frame = frames[index * SLOT_FRAME_FLOATS : (index + 1) * SLOT_FRAME_FLOATS]
                frame[:3], frame[4:7] = s.view[0, :3], s.view[1, :3]
                frame[3] = s.texels_per_unit(size)
                faces[2 * li + fi // 4, fi % 4] = index
                index += 1
        ubo = self._slot_ubo(data.tobytes() + faces.tobytes())

        # visibility pass: every light in one draw (6 per draw), or one draw per light
        width, height = ctx.view.width, ctx.view.height
        vis_tex, vis_fbs = self._visibility_array(width, height, len(scene.lights))
        values = {name: settings[name] for name in ("kernel", "bias_constant", "bias_slope", "normal_offset")}
        values["map_size"] = size
        samplers = {"g_position": ctx.gbuffer.position, "g_normal": ctx.gbuffer.normal, "shadow_depth": depth_tex}
        scratch_bytes = 0
        footprints = None
        with ctx.timer.section("sm_visibility", vis_fbs[-1]):
            if settings["one_pass"]:
                draws = self._fused_targets(width, height, len(scene.lights))
                pcs = visibility_push_constants(settings["filter"], one_pass=True)
                reach = margin_texels(settings["filter"]) + settings["normal_offset"] + 2.0
                rects = [
                    shadow_footprint(light, casters[li], slots[li], scene, ctx.view, reach, world)
                    if settings["scissor"]
                    else None
                    for li, light in enumerate(scene.lights)
                ]
                boxes = np.zeros((gpu_util.MAX_LIGHTS, 4), np.int32)
                boxes[:, 2:] = (width, height)  # lights without a footprint: the whole view
                for li, r in enumerate(rects):
                    if r is not None:
                        boxes[li] = r
                frame_ubo = self._slot_frame_ubo(frames.tobytes() + boxes.tobytes())
                footprints = []
                for first, count, fb, scratch in draws:
                    rect = union_rect(rects[first : first + count], width, height)
                    footprints.append(rect)
                    if rect is not None:  # outside the footprint every light of the draw reads lit
                        with fb.bind():
                            fb.clear(color=(1.0, 1.0, 1.0, 1.0))
                        if rect[2] == 0 or rect[3] == 0:
                            for k in range(len(scratch)):
                                with vis_fbs[first + 1 + k].bind():
                                    vis_fbs[first + 1 + k].clear(color=(1.0, 1.0, 1.0, 1.0))
                            continue
                    vsh = fused_visibility_shader(settings["filter"], count)
                    vsh.bind()
                    vsh.uniform_block("light_data", ctx.light_ubo)
                    vsh.uniform_block("shadow_data", ubo)
                    vsh.uniform_block("slot_frames", frame_ubo)
                    for name, tex in samplers.items():
                        vsh.uniform_sampler(name, tex)
                    gpu_util.set_push_constants(vsh, pcs, values | {"light_first": first})
                    gpu_util.draw_fullscreen(vsh, fb, (width, height), scissor=rect)
                    if scratch:
                        csh = copy_shader()
                        csh.bind()
                        for k, image in enumerate(scratch):
                            csh.uniform_sampler("source", image)
                            gpu_util.draw_fullscreen(csh, vis_fbs[first + 1 + k], (width, height))
                    scratch_bytes += sum(gpu_util.texture_bytes(t) for t in scratch)
            else:
                vsh = visibility_shader(settings["filter"])
                vsh.bind()
                vsh.uniform_block("light_data", ctx.light_ubo)
                vsh.uniform_block("shadow_data", ubo)
                for name, tex in samplers.items():
                    vsh.uniform_sampler(name, tex)
                pcs = visibility_push_constants(settings["filter"])
                for li, fb in enumerate(vis_fbs):
                    gpu_util.set_push_constants(vsh, pcs, values | {"light_index": li})
                    gpu_util.draw_fullscreen(vsh, fb, (width, height))

        if settings["cull_front"] and any(not o.mesh.report.closed for objs in casters for o in objs if not o.is_floor):
            info["warnings"].append("shadow-map: front-face culling applies to closed meshes only; open ones cull none")
        info.update(
            layers=n_layers,
            map_size=size,
            layouts=layouts,
            depth_bytes=gpu_util.texture_bytes(depth_tex, max(n_layers, 1)),
            visibility_bytes=gpu_util.texture_bytes(vis_tex, len(scene.lights)),
            gpu_bytes=gpu_util.texture_bytes(depth_tex, max(n_layers, 1))
            + gpu_util.texture_bytes(vis_tex, len(scene.lights))
            + scratch_bytes,
            depth_reused=bool(reused),
            face_culling=culling,
            light_sizes=[self.light_size(settings, i) for i in range(len(scene.lights))],
            footprints=footprints if settings["one_pass"] else None,
            texel_world=[[None if s is None else round(s.texel_at_casters, 6) for s in ls] for ls in slots],
        )
        return TechniqueResult(visibility=vis_tex, info=info)

    def _depth_pass(self, dsh, lights, slots, casters, batches, fbs, size, culling, chunks=True) -> list:
        """Draw every slot's map; returns the face culling each light's maps were drawn with.

        A map drawn with some caster's back faces culled is checked when that caster has caps
        facing the light (see :func:`hole_caps`): the caps are drawn against the map, and when
        any of them is nearer than what the map stored, the map is drawn again with every face."""
        dsh.bind()
        checks = []
        for li, (ls, objs, modes) in enumerate(zip(slots, casters, culling)):
            for s in ls:
                if s is None:
                    continue
                self._draw_slot(dsh, s, objs, modes, batches, fbs[s.layer], size, chunks)
                caps = [
                    caps_facing(lights[li], o, self._caps(o.mesh)) for o, mode in zip(objs, modes) if mode == "BACK"
                ]
                caps = [c for c in caps if len(c)]
                if caps:
                    checks.append((li, s, np.concatenate(caps)))
        used = [list(modes) for modes in culling]
        for li, s, caps in checks:
            if self._caps_show(dsh, s, caps, size):
                none = ["NONE" if mode == "BACK" else mode for mode in culling[li]]
                dsh.bind()
                self._draw_slot(dsh, s, casters[li], none, batches, fbs[s.layer], size, chunks)
                used[li] = none
                self.counters["depth_redrawn"] += 1
        return used

    def _caps_show(self, dsh, s, caps: np.ndarray, size: int) -> bool:
        """Whether any of the world triangles ``caps`` is nearer than the map of slot ``s``."""
        from gpu_extras.batch import batch_for_shader

        if self._cap_target is None or self._cap_target[0] != size:
            tex = gpu_util.new_texture((size, size), "shadow-map hole check", format="R8")
            self._cap_target = (size, tex, {})
        _, tex, fbs = self._cap_target
        fb = fbs.get(s.layer)
        if fb is None:
            fb = fbs[s.layer] = gpu.types.GPUFrameBuffer(
                depth_slot=compat.layer_attachment(self._depth[2], s.layer), color_slots=(tex,)
            )
        batch = batch_for_shader(dsh, "TRIS", {"pos": caps.reshape(-1, 3).astype(np.float32)})
        with fb.bind():
            gpu.state.viewport_set(0, 0, size, size)
            fb.clear(color=(0.0, 0.0, 0.0, 0.0))
            gpu.state.viewport_set(*s.viewport(size))
            gpu.state.depth_test_set("LESS")
            gpu.state.depth_mask_set(False)
            gpu.state.blend_set("NONE")
            gpu.state.face_culling_set("NONE")
            try:
                dsh.bind()
                dsh.uniform_float("mvp", mathutils.Matrix(s.view_proj.tolist()))
                dsh.uniform_float("axis", tuple(s.axis))
                dsh.uniform_float("depth_near", s.near)
                dsh.uniform_float("depth_inv_range", 1.0 / (s.far - s.near))
                batch.draw(dsh)
            finally:
                gpu.state.depth_test_set("NONE")
            # read back only the texels the caps can cover
            clip = np.c_[caps.reshape(-1, 3), np.ones(caps.size // 3)] @ s.lookup_matrix(size).T
            x0, y0, x1, y1 = 0, 0, size, size
            if np.all(clip[:, 3] > 0.0):
                t = (clip[:, :2] / clip[:, 3:4] * 0.5 + 0.5) * size
                x0, y0 = np.clip(np.floor(t.min(axis=0)).astype(int) - 1, 0, size)
                x1, y1 = np.clip(np.ceil(t.max(axis=0)).astype(int) + 1, 0, size)
            if x1 <= x0 or y1 <= y0:
                return False
            seen = fb.read_color(int(x0), int(y0), int(x1 - x0), int(y1 - y0), 1, 0, "FLOAT")
        return bool(np.any(gpu_util.buffer_to_numpy(seen) > 0.0))

    def _draw_slot(self, dsh, s, objs, modes, batches, fb, size, chunks=True) -> None:
        with fb.bind():
            gpu.state.viewport_set(0, 0, size, size)
            fb.clear(depth=1.0)
            gpu.state.viewport_set(*s.viewport(size))
            gpu.state.depth_test_set("LESS")
            gpu.state.depth_mask_set(True)
            gpu.state.blend_set("NONE")
            gpu.state.color_mask_set(False, False, False, False)
            vp = s.view_proj
            axis = s.axis
            try:
                for o, mode in zip(objs, modes):
                    m = o.matrix
                    flip = np.linalg.det(m[:3, :3]) < 0.0  # a mirroring model matrix turns windings
                    gpu.state.face_culling_set(mode)
                    gpu.state.front_facing_set(bool(flip))
                    a = axis[:3] @ m[:3, :3]
                    w = float(axis[:3] @ m[:3, 3] + axis[3])
                    dsh.uniform_float("mvp", mathutils.Matrix((vp @ m).tolist()))
                    dsh.uniform_float("axis", (*a, w))
                    dsh.uniform_float("depth_near", s.near)
                    dsh.uniform_float("depth_inv_range", 1.0 / (s.far - s.near))
                    batch, bounds, n_tris = batches[id(o)]
                    ranges = chunk_ranges(bounds, vp @ m) if chunks else [[0, len(bounds) * CHUNK_TRIANGLES]]
                    if ranges == [[0, len(bounds) * CHUNK_TRIANGLES]]:
                        batch.draw(dsh)
                    else:  # only the chunks the slot's frustum can hold: the same depths
                        for first, count in ranges:
                            batch.draw_range(dsh, elem_start=3 * first, elem_count=3 * min(count, n_tris - first))
            finally:
                gpu.state.face_culling_set("NONE")
                gpu.state.front_facing_set(False)
                gpu.state.color_mask_set(True, True, True, True)
                gpu.state.depth_test_set("NONE")
                gpu.state.depth_mask_set(False)
