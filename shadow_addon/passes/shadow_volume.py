"""Shadow volumes: exact hard shadows on closed, open and non-manifold meshes.

Method (docs/shadow_volume.md has the derivation):

1. **Adjacency, once per mesh** (:mod:`..core.adjacency`, numpy): edge records (an edge's
   vertices and up to two of its faces with their walking direction) and face planes,
   uploaded as float32 data textures and cached in ``Resources`` under ``mesh.key``.
2. **Volumes on the GPU, per light**: a face-sign pass writes each face's sign ``s``
   (faces the light / away / edge-on) into an R16F texture, one point per face; then two
   instanced draws per mesh (edge records as indexed quads, triangles as cap pairs) read
   it: each edge's multiplicity is ``m = sum d * s``, silhouette quads and caps are
   extruded to infinity (w = 0) and drawn with an infinite-far projection (same near
   plane), so nothing is clipped at the far end; non-silhouette edges collapse to
   nothing.  One sign per face, read by its edges and caps alike, keeps every triangle's
   volume closed.  The CPU sets one uniform block per mesh and light: its work does not
   grow with triangles.
   Every triangle is its own occluder, so the count is the number of triangles between a
   point and the light - exact on any mesh.  Closed, consistently oriented meshes with
   the light outside their bounds take the classic path (light-facing triangles only),
   which is exact there and draws half the caps.
3. **Counting without a stencil** (z-fail): volume faces add +-weight by facing into an
   R32F target with additive blending, only where they lie behind the G-buffer surface
   (compared in the fragment stage against the G-buffer world position, so the infinite
   projection needs no depth pre-pass).  A resolve pass turns "count != 0" into the
   visibility layer of the light (R16F array, 1 = lit) that the composite reads.

Only mesh objects cast; the floor receives.  ``debug`` also returns the counts
(``arrays['sv_count']``, (L, H, W)) and a colour image of the volumes
(``arrays['sv_debug']``, (H, W, 3) linear RGB: each light's colour where its volumes are
in front of the surface, brighter where the surface is in shadow).

Cached on the technique: the count target and the visibility array (per frame size and
light count), one uniform block per mesh and light, the two small template batches; per
mesh (in ``Resources``, by ``mesh.key``): the data textures, the sign texture and its points.
Settings are uniforms: changing them rebuilds nothing.
"""

from __future__ import annotations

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
  int debug_fog;          /* 0: count faces behind the surface (z-fail); 1: faces in front, as fog */
  int edge_records;       /* instances below this are edge records, the rest caster triangles */
  int front_only;         /* 1: only light-facing faces cast (closed mesh, light outside it) */
  int _pad0;
  int _pad1;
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


# -- per-mesh GPU data ------------------------------------------------------------------------------


def data_texture(rows: np.ndarray) -> gpu.types.GPUTexture:
    """(N, 4) values as an RGBA32F texture DATA_WIDTH wide (at least one row)."""
    n = len(rows)
    height = max(1, -(-n // DATA_WIDTH))
    data = np.zeros((height * DATA_WIDTH, 4), np.float32)
    data[:n] = rows
    buf = gpu.types.Buffer("FLOAT", data.size, data.reshape(-1))
    return gpu_util.new_texture((DATA_WIDTH, height), "shadow-volume mesh data", format="RGBA32F", data=buf)


class VolumeMesh:
    """One mesh's adjacency on the GPU: vertex, plane, caster-triangle and edge-record textures."""

    def __init__(self, mesh):
        adj = build_adjacency(mesh)
        self.adjacency = adj
        self.name = mesh.name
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
        self.n_faces = len(mesh.triangles)
        rows = max(1, -(-self.n_faces // DATA_WIDTH))
        self.signs = gpu_util.new_texture((DATA_WIDTH, rows), "shadow-volume signs", format="R16F")  # s(t) per face
        self.sign_fb = gpu.types.GPUFrameBuffer(color_slots=(self.signs,))
        self._sign_points = None
        self.n_records = adj.records
        self.n_instances = adj.records + len(adj.caster_faces)
        two = adj.record_faces[:, 1] >= 0
        consistent = bool(np.all(adj.record_dirs[two, 0] + adj.record_dirs[two, 1] == 0))
        self.closed = adj.open_edges == 0 and adj.nonmanifold_edges == 0 and consistent
        used = mesh.positions[mesh.triangles[adj.caster_faces]].reshape(-1, 3)
        if len(used):
            self.lo, self.hi = used.min(axis=0), used.max(axis=0)
        else:
            self.lo = self.hi = np.zeros(3)
        self.size = float(np.linalg.norm(self.hi - self.lo)) or 1.0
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

    def light_inside_bounds(self, light_obj: np.ndarray) -> bool:
        if light_obj[3] == 0.0:
            return False
        margin = 1e-3 * self.size
        return bool(np.all(light_obj[:3] >= self.lo - margin) and np.all(light_obj[:3] <= self.hi + margin))


# -- shaders ----------------------------------------------------------------------------------------


def _mesh_data_shader(key: str, stage: str, samplers, varyings, output: str, push_constants=()):
    """A shader whose vertex stage reads the mesh data textures (``volume_lib.glsl`` +
    ``<stage>_vert.glsl``, fragment ``<stage>_frag.glsl``): the VolumeBlock at slot 0, the
    data-texture layout as defines, one float attribute ``corner``."""

    def build():
        info = gpu.types.GPUShaderCreateInfo()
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
    mvp, depth_obj, depth_world, light_obj, tolerance, orientation, bias, debug_fog, records, front
) -> bytes:
    """The bytes of one ``VolumeBlock`` (std140: the scalars after ``light`` pack four to 16 bytes)."""
    floats = np.concatenate(
        [
            gpu_util.mat_std140(mvp),
            np.asarray(depth_obj, np.float32),
            np.asarray(depth_world, np.float32),
            np.asarray(light_obj, np.float32),
            np.array([tolerance, orientation, bias], np.float32),
        ]
    ).astype(np.float32)
    ints = np.array([int(debug_fog), records, int(front), 0, 0], np.int32)
    return floats.tobytes() + ints.tobytes()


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
        flat = [obj.mesh.name for obj in scene.objects if not obj.is_floor and not invertible(obj.matrix)]
        casters = [
            (index, obj, resources.cache("sv_mesh", obj.mesh.key, lambda m=obj.mesh: VolumeMesh(m)))
            for index, obj in enumerate(scene.objects)
            if not obj.is_floor and invertible(obj.matrix)
        ]
        visibility = self._targets(gbuf.width, gbuf.height, n_lights)
        sh = volume_shader()
        signer = sign_shader()
        resolve = resolve_shader()
        template = self._template_batch(sh)
        vp = volume_projection(view.proj_matrix) @ view.view_matrix
        depth_world = -view.view_matrix[2]
        bias = settings["bias"] * scene.radius
        debug = settings["debug"]
        modes = set()
        counts_np, layers_np = [], []

        def block(index, obj, vm, light_index, light, mode_value):
            """The uniform block of one mesh and light (mode 0: count, 1: debug fog: ``debug_fog``)."""
            light_obj = light_in_object(light, obj.matrix)
            if settings["casters"] == "auto":
                front = vm.closed and not vm.light_inside_bounds(light_obj)
            else:
                front = settings["casters"] == "front"
            modes.add("front" if front else "both")
            if light_obj[3] == 0.0:
                tolerance = PLANE_TOLERANCE
            else:
                tolerance = PLANE_TOLERANCE * (float(np.linalg.norm(light_obj[:3])) + vm.size)
            orientation = 1.0 if np.linalg.det(obj.matrix[:3, :3]) >= 0 else -1.0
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
            )
            return self._ubo((index, light_index, mode_value), data)

        def face_signs(index, obj, vm, light_index, light):
            """s(t) of every face of this object for this light, into its mesh's sign texture.

            Run right before the object's own volumes: objects that share a mesh (Blender's
            duplicates) share the texture, and each needs its own signs."""
            gpu.state.blend_set("NONE")
            with vm.sign_fb.bind():
                gpu.state.viewport_set(0, 0, vm.signs.width, vm.signs.height)
                signer.bind()
                signer.uniform_block("vol", block(index, obj, vm, light_index, light, 0))
                signer.uniform_sampler("planes", vm.planes)
                vm.sign_points(signer).draw(signer)

        def draw_volumes(light_index, light, mode_value):
            """Every caster's volume faces into the bound target, with additive blending."""
            for index, obj, vm in casters:
                if vm.n_instances == 0:
                    continue
                face_signs(index, obj, vm, light_index, light)
                gpu.state.viewport_set(0, 0, gbuf.width, gbuf.height)
                gpu.state.blend_set("ADDITIVE_PREMULT")
                sh.bind()
                sh.uniform_block("vol", block(index, obj, vm, light_index, light, mode_value))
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
                for sample in points:
                    with self._count_fb.bind():
                        gpu.state.viewport_set(0, 0, gbuf.width, gbuf.height)
                        self._count_fb.clear(color=(0.0, 0.0, 0.0, 0.0))
                        draw_volumes(i, sample, 0)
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
                    with fb.bind():
                        gpu.state.viewport_set(0, 0, gbuf.width, gbuf.height)
                        fb.clear(color=(0.0, 0.0, 0.0, 0.0))
                        draw_volumes(i, light, 1)
                    layers_np.append(gpu_util.read_framebuffer_layer(fb, gbuf.width, gbuf.height))
            if not lights:
                with self._layer_fbs[0].bind():
                    self._layer_fbs[0].clear(color=(1.0, 1.0, 1.0, 1.0))

        # uniform blocks are keyed (object index, light index, mode): drop those of objects or lights now gone
        self._ubos = {k: u for k, u in self._ubos.items() if k[0] < len(scene.objects) and k[1] < len(lights)}
        info = {
            "meshes": [{"name": vm.name, "closed": vm.closed, **vm.adjacency.as_dict()} for _, _, vm in casters],
            "caster_modes": sorted(modes),
            "instances_per_light": int(sum(vm.n_instances for _, _, vm in casters)),
            "light_samples": [settings["samples"] if has_size(light) else 1 for light in lights],
            "draw_calls_per_light": 3 * len(casters),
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
