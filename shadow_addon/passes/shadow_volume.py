"""Shadow volumes: exact hard shadows on closed, open and non-manifold meshes.

Method (docs/shadow_volume.md has the derivation and the correctness arguments):

1. **Adjacency, once per mesh** (:mod:`..core.adjacency`, numpy): edge records (an edge's
   vertices and up to two of its faces with their walking direction) and face planes,
   cached in ``Resources`` under ``mesh.key``.  Every triangle is its own occluder, so the
   count of volumes containing a point is the number of triangles between it and the light -
   exact on any mesh.  Each edge's quad carries the multiplicity ``m = sum d * s`` of its
   faces (``s``: faces the light / away / edge-on); an edge with ``m = 0`` adds nothing.
   Closed, consistently oriented meshes with the light outside their bounds take the classic
   path (light-facing triangles only), which is exact there.
2. **Volumes** (``method``):

   - ``silhouette`` (default): per object and light sample, numpy computes every face's sign
     from the face planes and every record's ``m``, keeps the records with ``m != 0`` and
     draws only those quads, as index buffers into one static vertex buffer per mesh (each
     vertex twice: at its place and extruded to infinity in the vertex shader).  Caps
     (the light-facing / all signed triangles and their projections to infinity) are drawn
     only for z-fail.  Vertex work grows with the silhouette, not with the mesh.
   - ``all-edges``: the GPU path: a face-sign pass writes ``s`` into an R16F texture, then
     every edge record and every caster triangle is instanced; non-silhouette edges collapse
     in the vertex shader.  Kept for comparison and as the fallback.

3. **Counting without a stencil**: volume faces add +-weight into an R32F target with
   additive blending, compared in the fragment stage against the G-buffer world position
   (the infinite projection needs no depth pre-pass).  **z-fail** counts faces behind the
   biased test point (with caps; right with the camera inside a volume).  **z-pass** counts
   faces in front of it, with the opposite signs so the number is the same; the silhouette
   method takes it, without caps, for an object and light whose volumes provably miss the
   camera's near-plane rectangle (the object's box outside the convex hull of that rectangle
   and the light).  A resolve pass turns "count != 0" into the visibility layer of the light
   (R16F array, 1 = lit) that the composite reads.

Only mesh objects cast; the floor receives.  ``debug`` also returns the counts
(``arrays['sv_count']``, (L, H, W)) and a colour image of the volumes
(``arrays['sv_debug']``, (H, W, 3) linear RGB: each light's colour where its volumes are
in front of the surface, brighter where the surface is in shadow).

Cached on the technique: the count target and the visibility array (per frame size and
light count), one uniform block per mesh, light and mode, the all-edges template batches;
per mesh (in ``Resources``, by ``mesh.key``): the adjacency, the silhouette method's arrays
and vertex buffer (``sv_mesh``), the all-edges data textures (``sv_mesh_gpu``).  Nothing
that depends on a light is kept between frames: every frame finds its silhouettes anew.
"""

from __future__ import annotations

import time

import bpy  # noqa: F401  (Blender first: gpu and mathutils exist only once it is loaded)
import gpu
import numpy as np

from ..core import compat, gpu_util
from ..core.adjacency import build_adjacency
from ..core.lightshape import has_size, sample_lights
from ..core.settings import Setting
from .technique import Technique, TechniqueResult

DATA_SHIFT = 12
DATA_WIDTH = 1 << DATA_SHIFT
"""Width of the mesh data textures (index i sits at (i % width, i // width)); the shaders get
both as defines."""

COUNT_EPS = 0.5
"""A z-fail count further than this from 0 means shadowed (counts are exact small integers in
float32); the resolve shader and :func:`debug_image` both test it (the shader as a define)."""

FAR_EPSILON = 1e-3
"""The volume projection maps z to (1 - eps) w - (2 - eps) near: points at infinity (w = 0 in
the world) land strictly inside the far plane while the near plane stays where it was."""

PLANE_TOLERANCE = 1e-5
"""A face whose plane passes within this fraction of (light distance + mesh size) of a point
light, or at this angle (radians) to a sun's direction, is edge-on: it casts nothing."""

CASTER_MODES = ("auto", "front", "both")
METHODS = ("silhouette", "all-edges")
COUNTINGS = ("auto", "z-fail")

COUNT_ZFAIL, COUNT_FOG, COUNT_ZPASS = 0, 1, 2
"""``VolumeBlock.count_mode``: faces behind the test point (z-fail), the debug fog, faces in front
of it (z-pass); the fragment shader gets them as defines."""

CLIP_PLANES = 6
"""z-pass volumes are clipped (gl_ClipDistance) to the box around every receiver and the near-plane
rectangle: no segment from the camera to a visible surface leaves it."""

ZPASS_MARGIN = 1e-4
"""The z-pass test keeps an object's box this many scene radii clear of the hull of the
near-plane rectangle and the light (and grows the rectangle by this share)."""
MAX_SAMPLES = 64
"""Most light samples per light (``samples``): each one is a full volume pass."""

VOLUME_BLOCK_GLSL = """
struct VolumeBlock {
  mat4 mvp;          /* raw mesh coordinates -> clip, infinite far plane */
  vec4 depth_obj;    /* row: mesh point (homogeneous) -> view depth (distance along the view axis) */
  vec4 depth_world;  /* row: world point -> view depth */
  vec4 light;        /* light in mesh coordinates: (position, 1) or (direction towards the sun, 0) */
  float plane_tolerance;  /* a face whose plane passes this close to the light is edge-on: casts nothing */
  float orientation;      /* +1, or -1 for a mirroring model matrix (it turns the windings) */
  float depth_bias;       /* test point moved this far towards the camera (view depth units) */
  int count_mode;         /* COUNT_ZFAIL: faces behind the test point; COUNT_ZPASS: in front; COUNT_FOG: debug */
  int edge_records;       /* all-edges: instances below this are edge records, the rest caster triangles */
  int front_only;         /* all-edges: 1: only light-facing faces cast (closed mesh, light outside it) */
  int _pad0;
  int _pad1;
  vec4 clip_planes[CLIP_PLANES]; /* silhouette z-pass: keep dot(plane, mesh point) >= 0 (gl_ClipDistance) */
};
"""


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
    planes = np.zeros((6, 4))
    for k in range(3):
        planes[2 * k, k], planes[2 * k, 3] = 1.0, -lo[k]
        planes[2 * k + 1, k], planes[2 * k + 1, 3] = -1.0, hi[k]
    return planes


def receiver_box_planes(resources, scene, near_quad) -> np.ndarray | None:
    """World clip planes (6, 4) of the box around every object (the floor and non-casters too: all
    that the G-buffer can show) and the near-plane rectangle, grown by ZPASS_MARGIN radii; None when
    a bound is not finite."""

    def bounds(mesh):
        finite = mesh.positions[np.all(np.isfinite(mesh.positions), axis=1)]
        return (finite.min(axis=0), finite.max(axis=0)) if len(finite) else None

    points = [near_quad]
    for obj in scene.objects:
        b = resources.cache("sv_bounds", obj.mesh.key, lambda m=obj.mesh: bounds(m))
        if b is not None:
            points.append(box_corners(b[0], b[1], obj.matrix))
    points = np.vstack(points)
    if not np.all(np.isfinite(points)):
        return None
    margin = ZPASS_MARGIN * scene.radius
    return clip_box_planes(points.min(axis=0) - margin, points.max(axis=0) + margin)


def box_corners(lo, hi, matrix) -> np.ndarray:
    """The 8 corners of the box ``lo``-``hi`` (mesh coordinates) in the world, (8, 3)."""
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return c @ matrix[:3, :3].T + matrix[:3, 3]


# -- per-mesh data ------------------------------------------------------------------------------------


class _MeshShape:
    """What both methods need of a mesh: its adjacency, closedness and the bounds of its casters."""

    def __init__(self, mesh, adj):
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


def data_texture(rows: np.ndarray) -> gpu.types.GPUTexture:
    """(N, 4) values as an RGBA32F texture DATA_WIDTH wide (at least one row)."""
    n = len(rows)
    height = max(1, -(-n // DATA_WIDTH))
    data = np.zeros((height * DATA_WIDTH, 4), np.float32)
    data[:n] = rows
    buf = gpu.types.Buffer("FLOAT", data.size, data.reshape(-1))
    return gpu_util.new_texture((DATA_WIDTH, height), "shadow-volume mesh data", format="RGBA32F", data=buf)


class VolumeMesh(_MeshShape):
    """``all-edges``: one mesh's adjacency on the GPU: vertex, plane, caster-triangle and edge-record textures."""

    def __init__(self, mesh, adj=None):
        adj = build_adjacency(mesh) if adj is None else adj
        super().__init__(mesh, adj)
        verts = np.zeros((len(mesh.positions), 4), np.float32)
        verts[:, :3] = np.nan_to_num(mesh.positions, nan=0.0, posinf=0.0, neginf=0.0)
        tris = np.zeros((len(adj.caster_faces), 4), np.float32)
        tris[:, :3] = mesh.triangles[adj.caster_faces]
        tris[:, 3] = adj.caster_faces
        recs = np.zeros((adj.records, 4), np.float32)
        recs[:, :2] = adj.record_vertices
        recs[:, 2:] = adj.record_dirs * (adj.record_faces + 1.0)
        self.vertices = data_texture(verts)
        self.planes = data_texture(adj.planes.astype(np.float32))
        self.triangles = data_texture(tris)
        self.records = data_texture(recs)
        rows = max(1, -(-self.n_faces // DATA_WIDTH))
        self.signs = gpu_util.new_texture((DATA_WIDTH, rows), "shadow-volume signs", format="R16F")  # s(t) per face
        self.sign_fb = gpu.types.GPUFrameBuffer(color_slots=(self.signs,))
        self._sign_points = None
        self.n_instances = adj.records + len(adj.caster_faces)
        self.bytes = sum(
            gpu_util.texture_bytes(t) for t in (self.vertices, self.planes, self.triangles, self.records, self.signs)
        )

    def sign_points(self, shader):
        """One point per face for the face-sign pass (a plain draw: llvmpipe pays per instance)."""
        if self._sign_points is None:
            from gpu_extras.batch import batch_for_shader

            self._sign_points = batch_for_shader(shader, "POINTS", {"corner": np.zeros(self.n_faces, np.float32)})
            self.bytes += 4 * self.n_faces
        return self._sign_points


class SilhouetteMesh(_MeshShape):
    """``silhouette``: one mesh's adjacency laid out for the per-light numpy work, and its vertex buffer.

    Light-independent, built once per mesh: face normals and offsets (float64, contiguous), each
    record's two face slots (an empty slot points at index ``n_faces``, an always-zero sign) and
    directions, its vertices, the caster triangles, and a GPU vertex buffer holding every vertex
    twice, ``(p, 1)`` at ``i`` and ``(p, 0)`` (extruded to infinity by the shader) at ``V + i``.
    """

    def __init__(self, mesh, adj=None):
        adj = build_adjacency(mesh) if adj is None else adj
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
        self._positions = np.nan_to_num(mesh.positions, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)
        self._vbo = None
        self._scratch = None
        self.bytes = 0

    def vertex_buffer(self) -> gpu.types.GPUVertBuf:
        if self._vbo is None:
            v = self.n_vertices
            pos = np.zeros((2 * v, 4), np.float32)
            pos[:v, :3] = pos[v:, :3] = self._positions
            pos[:v, 3] = 1.0
            fmt = gpu.types.GPUVertFormat()
            fmt.attr_add(id="pos", comp_type="F32", len=4, fetch_mode="FLOAT")
            self._vbo = gpu.types.GPUVertBuf(fmt, 2 * v)
            self._vbo.attr_fill("pos", pos)
            self.bytes = pos.nbytes
            self._positions = None
        return self._vbo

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
        """Triangles (N, 3) of indices into :meth:`vertex_buffer`, grouped by weight magnitude.

        Record ``u < v`` gives the quad ``(v, u, u_inf, v_inf)`` (as today's template) with weight
        ``m``: wound that way for ``m > 0``, reversed for ``m < 0``, drawn with weight ``|m|``.
        With ``caps``, every face with ``s != 0`` adds its near cap ``(a, b, c)`` and far cap
        ``(a_inf, c_inf, b_inf)``, wound reversed for ``s = -1``, to the weight-1 group.
        """
        v = self.n_vertices
        u, w = self.rec_u[records], self.rec_v[records]
        ui, wi = u + v, w + v
        pos = m > 0
        t = np.empty((len(records), 2, 3), np.int32)
        t[:, 0, 0] = w
        t[:, 0, 1] = np.where(pos, u, ui)
        t[:, 0, 2] = np.where(pos, ui, u)
        t[:, 1, 0] = w
        t[:, 1, 1] = np.where(pos, ui, wi)
        t[:, 1, 2] = np.where(pos, wi, ui)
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


# -- shaders ----------------------------------------------------------------------------------------


def _count_defines(info) -> None:
    info.define("CLIP_PLANES", str(CLIP_PLANES))
    for name, value in (("COUNT_ZFAIL", COUNT_ZFAIL), ("COUNT_FOG", COUNT_FOG), ("COUNT_ZPASS", COUNT_ZPASS)):
        info.define(name, str(value))


def _mesh_data_shader(key: str, stage: str, samplers, varyings, output: str, push_constants=()):
    """A shader whose vertex stage reads the mesh data textures (``volume_lib.glsl`` +
    ``<stage>_vert.glsl``, fragment ``<stage>_frag.glsl``): the VolumeBlock at slot 0, the
    data-texture layout as defines, one float attribute ``corner``."""

    def build():
        info = gpu.types.GPUShaderCreateInfo()
        _count_defines(info)
        info.define("DATA_SHIFT", str(DATA_SHIFT))
        info.define("DATA_WIDTH", str(DATA_WIDTH))
        info.typedef_source(VOLUME_BLOCK_GLSL)
        info.uniform_buf(0, "VolumeBlock", "vol")
        for pc in push_constants:
            info.push_constant(*pc)
        for slot, name in enumerate(samplers):
            info.sampler(slot, "FLOAT_2D", name)
        info.vertex_in(0, "FLOAT", "corner")
        info.vertex_out(gpu_util.interface(f"{key}_iface", *varyings))
        info.fragment_out(0, "VEC4", output)
        info.vertex_source(gpu_util.shader_source("shadow_volume/volume_lib.glsl", f"shadow_volume/{stage}_vert.glsl"))
        info.fragment_source(gpu_util.shader_source(f"shadow_volume/{stage}_frag.glsl"))
        return info

    return gpu_util.cached_shader(key, build)


def volume_shader() -> gpu.types.GPUShader:
    return _mesh_data_shader(
        "shadow_volume",
        "volume",
        ["vertices", "signs", "triangles", "records", "g_position"],
        [("smooth", "VEC2", "depth_h"), ("flat", "FLOAT", "weight")],
        "out_count",
        push_constants=[("INT", "instance_offset")],  # first instance of this draw (edges, then triangles)
    )


_CLIP_SUPPORT: list = []
"""[bool] once known: whether the silhouette shader compiled with gl_ClipDistance writes."""


def silhouette_shader() -> tuple[gpu.types.GPUShader, bool]:
    """The silhouette method's volume shader and whether it clips: indexed triangles of a mesh's
    vertex buffer (``pos``: xyz, w = 1 in place / 0 at infinity), weight magnitude as a push
    constant.  A backend that refuses the clip-distance writes gets the shader without them (z-pass
    then draws unclipped: the same counts, more fill)."""

    def build(clip):
        info = gpu.types.GPUShaderCreateInfo()
        _count_defines(info)
        if clip:
            info.define("USE_CLIP_DISTANCES")
        info.typedef_source(VOLUME_BLOCK_GLSL)
        info.uniform_buf(0, "VolumeBlock", "vol")
        info.push_constant("FLOAT", "group_weight")
        info.sampler(0, "FLOAT_2D", "g_position")
        info.vertex_in(0, "VEC4", "pos")
        info.vertex_out(
            gpu_util.interface("shadow_silhouette_iface", ("smooth", "VEC2", "depth_h"), ("flat", "FLOAT", "weight"))
        )
        info.fragment_out(0, "VEC4", "out_count")
        info.vertex_source(gpu_util.shader_source("shadow_volume/silhouette_vert.glsl"))
        info.fragment_source(gpu_util.shader_source("shadow_volume/volume_frag.glsl"))
        return info

    if not _CLIP_SUPPORT:
        try:
            gpu_util.cached_shader("shadow_volume_silhouette", lambda: build(True))
            _CLIP_SUPPORT.append(hasattr(gpu.state, "clip_distances_set"))
        except Exception:
            _CLIP_SUPPORT.append(False)
    if _CLIP_SUPPORT[0]:
        return gpu_util.cached_shader("shadow_volume_silhouette", lambda: build(True)), True
    return gpu_util.cached_shader("shadow_volume_silhouette_noclip", lambda: build(False)), False


def sign_shader() -> gpu.types.GPUShader:
    return _mesh_data_shader("shadow_volume_sign", "sign", ["planes"], [("flat", "FLOAT", "face_s")], "out_sign")


def resolve_shader() -> gpu.types.GPUShader:
    return gpu_util.fullscreen_shader(
        "shadow_volume_resolve",
        "shadow_volume/resolve_frag.glsl",
        defines={"COUNT_EPS": COUNT_EPS},
        push_constants=[("FLOAT", "weight")],  # share of the light this sample stands for (1: hard shadows)
        samplers=[("FLOAT_2D", "counts"), ("FLOAT_2D", "g_position")],
        outputs=[("VEC4", "out_visibility")],
    )


def volume_block_data(
    mvp, depth_obj, depth_world, light_obj, tolerance, orientation, bias, count_mode, records, front, clip=None
) -> bytes:
    """The bytes of one ``VolumeBlock`` (std140: the scalars after ``light`` pack four to 16 bytes,
    then the clip planes, (CLIP_PLANES, 4) in mesh coordinates, zero when not clipping)."""
    floats = np.concatenate(
        [
            gpu_util.mat_std140(mvp),
            np.asarray(depth_obj, np.float32),
            np.asarray(depth_world, np.float32),
            np.asarray(light_obj, np.float32),
            np.array([tolerance, orientation, bias], np.float32),
        ]
    ).astype(np.float32)
    ints = np.array([int(count_mode), records, int(front), 0, 0], np.int32)
    planes = np.zeros((CLIP_PLANES, 4), np.float32) if clip is None else np.asarray(clip, np.float32)
    return floats.tobytes() + ints.tobytes() + planes.tobytes()


# -- the technique ------------------------------------------------------------------------------------


class ShadowVolume(Technique):
    name = "shadow-volume"
    kind = "shadow"
    cli_title = "shadow volumes (--technique shadow-volume)"
    SETTINGS = (
        Setting(
            "bias",
            1e-4,
            "depth offset towards the camera for the z-fail test",
            min=0.0,
            max=0.1,
            unit="bounding radii",
            flag="--sv-bias",
            trades="More bias: less self-shadowing speckle on grazing faces, shadows shrink at contacts",
        ),
        Setting(
            "casters",
            "auto",
            "which triangles cast: 'both' (exact on any mesh), 'front' (light-facing only: "
            "closed meshes), 'auto' (front where the mesh is closed and the light outside it)",
            choices=CASTER_MODES,
            flag="--sv-casters",
            trades="Front faces only halve the volume geometry, exact on closed meshes only",
        ),
        Setting(
            "samples",
            1,
            "points on each light's shape that cast a volume, averaged into soft shadows (1: exact hard shadows)",
            min=1,
            max=MAX_SAMPLES,
            flag="--sv-samples",
            trades="More samples: smoother penumbrae from the light's radius or size, one volume pass per sample",
        ),
        Setting(
            "method",
            "silhouette",
            "how volumes are built: 'silhouette' (silhouette edges found per light on the CPU, z-pass "
            "without caps where the camera provably sees no volume start), 'all-edges' (every edge and "
            "triangle instanced on the GPU, z-fail with caps)",
            choices=METHODS,
            flag="--sv-method",
            trades="Same shadows; silhouette draws only silhouette quads (and caps where needed), all-edges "
            "has no per-light CPU work but vertex work for every edge",
        ),
        Setting(
            "counting",
            "auto",
            "silhouette method: 'auto' (z-pass without caps, clipped to the receivers' box, for each object and "
            "light whose volumes provably miss the camera's near-plane rectangle; z-fail elsewhere), 'z-fail' "
            "(always z-fail with caps, as all-edges)",
            choices=COUNTINGS,
            flag="--sv-counting",
            trades="auto draws no caps and clips the volumes where it can (same shadows up to pixels exactly on "
            "a volume edge); z-fail draws the caps everywhere, bit for bit as all-edges",
        ),
        Setting(
            "debug",
            False,
            "also write a picture of the volumes (<stem>_shadow-volume_volumes.png) and their counts (sv_count)",
            flag="--sv-debug",
            trades="Shows the method's internals; costs a readback",
        ),
    )

    def __init__(self, renderer):
        super().__init__(renderer)
        self._size = None
        self._counts = self._count_fb = None
        self._layers_tex = self._layers_fb = None
        self._visibility = None
        self._layer_fbs: list = []
        self._ubos: dict = {}
        self._template = None

    # -- resources ------------------------------------------------------------------------------
    def _targets(self, width: int, height: int, layers: int):
        if self._size != (width, height, layers):
            self._counts = gpu_util.new_texture((width, height), "shadow-volume counts", format="R32F")
            self._count_fb = gpu.types.GPUFrameBuffer(color_slots=(self._counts,))
            self._layers_tex = self._layers_fb = None
            self._visibility = gpu_util.new_texture((width, height), "shadow volumes", layers=layers, format="R16F")
            self._layer_fbs = [
                gpu.types.GPUFrameBuffer(color_slots=(compat.layer_attachment(self._visibility, i),))
                for i in range(layers)
            ]
            self._size = (width, height, layers)
        return self._visibility

    def _debug_target(self):
        if self._layers_tex is None:
            w, h, _ = self._size
            self._layers_tex = gpu_util.new_texture((w, h), "shadow-volume debug view", format="R32F")
            self._layers_fb = gpu.types.GPUFrameBuffer(color_slots=(self._layers_tex,))
        return self._layers_fb

    def _ubo(self, key, data: bytes):
        ubo = self._ubos.get(key)
        if ubo is None:
            ubo = gpu.types.GPUUniformBuf(data)
            self._ubos[key] = ubo
        else:
            ubo.update(data)
        return ubo

    def _template_batch(self, shader):
        """(edge quad: 4 vertices, 6 indices; caps: 6 vertices) templates, instanced per record / triangle."""
        if self._template is None:
            from gpu_extras.batch import batch_for_shader

            quad = batch_for_shader(
                shader, "TRIS", {"corner": [0.0, 1.0, 2.0, 3.0]}, indices=np.array([[0, 1, 2], [0, 2, 3]], np.int32)
            )
            caps = batch_for_shader(shader, "TRIS", {"corner": [float(k) for k in range(6)]})
            self._template = (quad, caps)
        return self._template

    def free(self) -> None:
        self._counts = self._count_fb = self._layers_tex = self._layers_fb = self._visibility = None
        self._layer_fbs = []
        self._ubos = {}
        self._template = None
        self._size = None

    # -- the frame ----------------------------------------------------------------------------------
    def run(self, ctx, settings: dict) -> TechniqueResult:
        scene, view, gbuf = ctx.scene, ctx.view, ctx.gbuffer
        lights = scene.lights
        n_lights = max(len(lights), 1)
        resources = ctx.renderer.resources
        method = settings["method"]
        silhouette = method == "silhouette"

        def mesh_data(mesh):
            adj = resources.cache("sv_adjacency", mesh.key, lambda: build_adjacency(mesh))
            if silhouette:
                return resources.cache("sv_mesh", mesh.key, lambda: SilhouetteMesh(mesh, adj))
            return resources.cache("sv_mesh_gpu", mesh.key, lambda: VolumeMesh(mesh, adj))

        flat = [obj.mesh.name for obj in scene.objects if not obj.is_floor and not invertible(obj.matrix)]
        casters = [
            (index, obj, mesh_data(obj.mesh))
            for index, obj in enumerate(scene.objects)
            if not obj.is_floor and invertible(obj.matrix)
        ]
        visibility = self._targets(gbuf.width, gbuf.height, n_lights)
        sh, can_clip = silhouette_shader() if silhouette else (volume_shader(), False)
        signer = None if silhouette else sign_shader()
        resolve = resolve_shader()
        template = None if silhouette else self._template_batch(sh)
        vp = volume_projection(view.proj_matrix) @ view.view_matrix
        depth_world = -view.view_matrix[2]
        bias = settings["bias"] * scene.radius
        debug = settings["debug"]
        near_quad = near_rectangle(view) if silhouette and settings["counting"] == "auto" else None
        clip = receiver_box_planes(resources, scene, near_quad) if near_quad is not None and can_clip else None
        modes = set()
        counts_np, layers_np = [], []
        quads = [0] * len(lights)
        caps = [0] * len(lights)
        counting = [set() for _ in lights]
        draws = [0] * len(lights)
        cpu_seconds = 0.0

        def light_params(obj, vm, light):
            """(light in mesh coordinates, front-only, plane tolerance, orientation) of one object and light."""
            light_obj = light_in_object(light, obj.matrix)
            if settings["casters"] == "auto":
                front = vm.closed and not vm.light_inside_bounds(light_obj)
            else:
                front = settings["casters"] == "front"
            if light_obj[3] == 0.0:
                tolerance = PLANE_TOLERANCE
            else:
                tolerance = PLANE_TOLERANCE * (float(np.linalg.norm(light_obj[:3])) + vm.size)
            orientation = 1.0 if np.linalg.det(obj.matrix[:3, :3]) >= 0 else -1.0
            return light_obj, front, tolerance, orientation

        def block(index, obj, vm, light_index, params, mode_value, clip=None):
            """The uniform block of one mesh and light in one counting mode (``clip``: world planes)."""
            light_obj, front, tolerance, orientation = params
            data = volume_block_data(
                vp @ obj.matrix,
                -(view.view_matrix @ obj.matrix)[2],
                depth_world,
                light_obj,
                tolerance,
                orientation,
                bias,
                mode_value,
                vm.n_records,
                front,
                None if clip is None else clip @ obj.matrix,
            )
            return self._ubo((index, light_index, mode_value), data)

        # -- silhouette: the volume triangles of every caster for one light (sample), found with numpy
        def silhouette_geometry(light):
            nonlocal cpu_seconds
            start = time.perf_counter()
            hull = None
            if near_quad is not None:
                hull = zpass_hull(near_quad, light, ZPASS_MARGIN * scene.radius)
            out = []
            for index, obj, vm in casters:
                params = light_params(obj, vm, light)
                light_obj, front, tolerance, orientation = params
                modes.add("front" if front else "both")
                zpass = hull is not None and outside_hull(hull, box_corners(vm.lo, vm.hi, obj.matrix))
                s = vm.signs(light_obj, orientation, tolerance, front)
                records, m = vm.silhouette(s)
                groups = vm.volume_triangles(s, records, m, caps=not zpass)
                n_caps = sum(len(t) for t in groups.values()) - 2 * len(records)
                out.append((index, obj, vm, params, zpass, groups, len(records), n_caps))
            cpu_seconds += time.perf_counter() - start
            return out

        def draw_silhouettes(light_index, geometry, fog):
            for index, obj, vm, params, zpass, groups, _, _ in geometry:
                if not groups:
                    continue
                mode_value = COUNT_FOG if fog else (COUNT_ZPASS if zpass else COUNT_ZFAIL)
                clipped = mode_value == COUNT_ZPASS and clip is not None
                if can_clip:
                    gpu.state.clip_distances_set(CLIP_PLANES if clipped else 0)
                vbo = vm.vertex_buffer()
                sh.bind()
                sh.uniform_block(
                    "vol", block(index, obj, vm, light_index, params, mode_value, clip if clipped else None)
                )
                sh.uniform_sampler("g_position", gbuf.position)
                for weight, tris in groups.items():
                    if len(tris):
                        batch = gpu.types.GPUBatch(
                            type="TRIS", buf=vbo, elem=gpu.types.GPUIndexBuf(type="TRIS", seq=tris)
                        )
                        sh.uniform_float("group_weight", float(weight))
                        batch.draw(sh)
                        draws[light_index] += not fog

        # -- all-edges: every record and triangle instanced, signs from a GPU pass
        def face_signs(index, obj, vm, light_index, params):
            """s(t) of every face of this object for this light, into its mesh's sign texture.

            Run right before the object's own volumes: objects that share a mesh (Blender's
            duplicates) share the texture, and each needs its own signs."""
            gpu.state.blend_set("NONE")
            with vm.sign_fb.bind():
                gpu.state.viewport_set(0, 0, vm.signs.width, vm.signs.height)
                signer.bind()
                signer.uniform_block("vol", block(index, obj, vm, light_index, params, COUNT_ZFAIL))
                signer.uniform_sampler("planes", vm.planes)
                vm.sign_points(signer).draw(signer)

        def draw_all_edges(light_index, light, fog):
            for index, obj, vm in casters:
                if vm.n_instances == 0:
                    continue
                params = light_params(obj, vm, light)
                modes.add("front" if params[1] else "both")
                face_signs(index, obj, vm, light_index, params)
                gpu.state.viewport_set(0, 0, gbuf.width, gbuf.height)
                gpu.state.blend_set("ADDITIVE_PREMULT")
                sh.bind()
                sh.uniform_block("vol", block(index, obj, vm, light_index, params, COUNT_FOG if fog else COUNT_ZFAIL))
                sh.uniform_sampler("vertices", vm.vertices)
                sh.uniform_sampler("signs", vm.signs)
                sh.uniform_sampler("triangles", vm.triangles)
                sh.uniform_sampler("records", vm.records)
                sh.uniform_sampler("g_position", gbuf.position)
                if vm.n_records:
                    sh.uniform_int("instance_offset", 0)
                    template[0].draw_instanced(sh, instance_start=0, instance_count=vm.n_records)
                if vm.n_instances > vm.n_records:
                    sh.uniform_int("instance_offset", vm.n_records)
                    template[1].draw_instanced(sh, instance_start=0, instance_count=vm.n_instances - vm.n_records)

        def draw_volumes(light_index, light, fog, geometry=None):
            """Every caster's volume faces into the bound target, with additive blending."""
            if silhouette:
                gpu.state.blend_set("ADDITIVE_PREMULT")
                try:
                    draw_silhouettes(light_index, geometry, fog)
                finally:
                    if can_clip:
                        gpu.state.clip_distances_set(0)
            else:
                draw_all_edges(light_index, light, fog)
            if not (silhouette or fog):
                counting[light_index].add("z-fail")
                draws[light_index] += 3 * sum(vm.n_instances > 0 for _, _, vm in casters)
                quads[light_index] += sum(vm.n_records for _, _, vm in casters)
                caps[light_index] += sum(2 * (vm.n_instances - vm.n_records) for _, _, vm in casters)
            gpu.state.blend_set("NONE")

        with ctx.timer.section("shadow_volume", self._layer_fbs[0]):
            gpu.state.depth_test_set("NONE")
            gpu.state.depth_mask_set(False)
            gpu.state.face_culling_set("NONE")
            gpu.state.point_size_set(1.0)
            for i, light in enumerate(lights):
                # soft shadows: one volume pass per point of the light's shape, each adding its share
                points = sample_lights(light, settings["samples"], scene.center) if has_size(light) else [light]
                soft = len(points) > 1
                if soft:
                    with self._layer_fbs[i].bind():
                        self._layer_fbs[i].clear(color=(0.0, 0.0, 0.0, 0.0))
                geometry = None
                for sample in points:
                    if silhouette:
                        geometry = silhouette_geometry(sample)
                        for g in geometry:
                            quads[i] += g[6]
                            caps[i] += g[7]
                            counting[i].add("z-pass" if g[4] else "z-fail")
                    with self._count_fb.bind():
                        gpu.state.viewport_set(0, 0, gbuf.width, gbuf.height)
                        self._count_fb.clear(color=(0.0, 0.0, 0.0, 0.0))
                        draw_volumes(i, sample, False, geometry)
                    resolve.bind()
                    resolve.uniform_float("weight", 1.0 / len(points))
                    resolve.uniform_sampler("counts", self._counts)
                    resolve.uniform_sampler("g_position", gbuf.position)
                    size = (gbuf.width, gbuf.height)
                    blend = "ADDITIVE_PREMULT" if soft else "NONE"
                    gpu_util.draw_fullscreen(resolve, self._layer_fbs[i], size, blend=blend)
                if debug:
                    counts_np.append(gpu_util.read_framebuffer_layer(self._count_fb, gbuf.width, gbuf.height))
                    fb = self._debug_target()
                    if silhouette and soft:
                        geometry = silhouette_geometry(light)
                    with fb.bind():
                        gpu.state.viewport_set(0, 0, gbuf.width, gbuf.height)
                        fb.clear(color=(0.0, 0.0, 0.0, 0.0))
                        draw_volumes(i, light, True, geometry)
                    layers_np.append(gpu_util.read_framebuffer_layer(fb, gbuf.width, gbuf.height))
            if not lights:
                with self._layer_fbs[0].bind():
                    self._layer_fbs[0].clear(color=(1.0, 1.0, 1.0, 1.0))

        # uniform blocks are keyed (object index, light index, mode): drop those of objects or lights now gone
        self._ubos = {k: u for k, u in self._ubos.items() if k[0] < len(scene.objects) and k[1] < len(lights)}
        n_samples = [settings["samples"] if has_size(light) else 1 for light in lights]
        info = {
            "meshes": [{"name": vm.name, "closed": vm.closed, **vm.adjacency.as_dict()} for _, _, vm in casters],
            "method": method,
            "caster_modes": sorted(modes),
            # per light, summed over its samples and casters: quads drawn (silhouette: records with
            # m != 0; all-edges: every record instanced), cap triangles drawn, z-pass / z-fail / mixed
            "volume_quads_per_light": quads,
            "caps_per_light": caps,
            "counting_per_light": [next(iter(c)) if len(c) == 1 else ("mixed" if c else "none") for c in counting],
            "draw_calls_per_light": draws,
            "silhouette_ms": round(cpu_seconds * 1000.0, 3),
            "light_samples": n_samples,
            "gpu_bytes": int(
                sum(vm.bytes for _, _, vm in casters)
                + gpu_util.texture_bytes(self._counts)
                + gpu_util.texture_bytes(visibility, n_lights)
            ),
            "warnings": [
                f"shadow-volume: {vm.name}: {vm.adjacency.dropped_faces} degenerate or non-finite triangles cast "
                "no shadow"
                for _, _, vm in casters
                if vm.adjacency.dropped_faces
            ]
            + [f"shadow-volume: {name}: its matrix is singular or not finite: it casts no shadow" for name in flat],
        }
        if not silhouette:
            info["instances_per_light"] = int(sum(vm.n_instances for _, _, vm in casters))
        arrays, images = {}, {}
        if debug and lights:
            arrays["sv_count"] = np.stack(counts_np).astype(np.float32)
            images["volumes"] = debug_image(np.stack(counts_np), np.stack(layers_np), lights)
        return TechniqueResult(visibility=visibility, arrays=arrays, images=images, info=info)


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
