"""Shadow volumes, the GPU resources: shaders, mesh data on the GPU, template batches.

Shaders are built from the declarations of :mod:`.interface` (the ``VolumeBlock`` typedef, push
constants, samplers, varyings, defines) with the stages in ``gpu_shaders/shadow_volume/``:

- :func:`silhouette_shader`: the silhouette method's volume faces (``silhouette_vert.glsl`` +
  ``volume_frag.glsl``), with gl_ClipDistance where the backend takes it;
- :func:`volume_shader` and :func:`sign_shader`: the all-edges method's instanced volume faces and
  its face-sign pass (``volume_lib.glsl`` + ``volume_vert.glsl`` / ``sign_vert.glsl``);
- :func:`resolve_shader`: count -> visibility, a full-screen pass.

Per mesh (cached in ``Resources`` by the technique): :class:`SilhouetteMesh` (the numpy plan of
:class:`.planning.SilhouettePlan` plus its vertex buffer) and :class:`VolumeMesh` (all-edges: the
adjacency as data textures).
"""

from __future__ import annotations

import bpy  # noqa: F401  (Blender first: gpu exists only once it is loaded)
import gpu
import numpy as np

from ...core import gpu_util
from . import interface as iface
from .adjacency import build_adjacency
from .planning import MeshShape, SilhouettePlan

# -- shaders ----------------------------------------------------------------------------------------


def _define_all(info, *defines: dict) -> None:
    for table in defines:
        for name, value in table.items():
            info.define(name, str(value))


def _mesh_data_shader(key: str, stage: str, samplers, varyings, output: str, push_constants=()):
    """A shader whose vertex stage reads the mesh data textures (``volume_lib.glsl`` +
    ``<stage>_vert.glsl``, fragment ``<stage>_frag.glsl``): the VolumeBlock at slot 0, the
    data-texture layout as defines, one float attribute ``corner``."""

    def build():
        info = gpu.types.GPUShaderCreateInfo()
        _define_all(info, iface.COUNTING_DEFINES, iface.DATA_DEFINES)
        info.typedef_source(iface.VOLUME_BLOCK.glsl())
        info.uniform_buf(0, iface.VOLUME_BLOCK.name, "vol")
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
        iface.VOLUME_SAMPLERS,
        iface.VOLUME_VARYINGS,
        "out_count",
        push_constants=iface.VOLUME_PUSH_CONSTANTS,
    )


def sign_shader() -> gpu.types.GPUShader:
    return _mesh_data_shader("shadow_volume_sign", "sign", iface.SIGN_SAMPLERS, iface.SIGN_VARYINGS, "out_sign")


_CLIP_SUPPORT: list = []
"""[bool] once known: whether the silhouette shader compiled with gl_ClipDistance writes."""


def _counting_info(clip: bool, defines, push_constants, samplers, vertex_in, iface_name, vertex_file):
    """A silhouette-volume shader's create-info: the counting defines (and ``defines``), the volume block,
    gl_ClipDistance writes when ``clip``, one vertex input, the volume fragment stage's count output."""
    info = gpu.types.GPUShaderCreateInfo()
    _define_all(info, iface.COUNTING_DEFINES, *defines)
    if clip:
        info.define("USE_CLIP_DISTANCES")
    info.typedef_source(iface.VOLUME_BLOCK.glsl())
    info.uniform_buf(0, iface.VOLUME_BLOCK.name, "vol")
    for pc in push_constants:
        info.push_constant(*pc)
    for slot, name in enumerate(samplers):
        info.sampler(slot, "FLOAT_2D", name)
    info.vertex_in(0, *vertex_in)
    info.vertex_out(gpu_util.interface(iface_name, *iface.VOLUME_VARYINGS))
    info.fragment_out(0, "VEC4", "out_count")
    info.vertex_source(gpu_util.shader_source(vertex_file))
    info.fragment_source(gpu_util.shader_source("shadow_volume/volume_frag.glsl"))
    return info


def _silhouette_info(clip: bool):
    return _counting_info(
        clip,
        (),
        iface.SILHOUETTE_PUSH_CONSTANTS,
        iface.SILHOUETTE_SAMPLERS,
        ("VEC4", "pos"),
        "shadow_silhouette_iface",
        "shadow_volume/silhouette_vert.glsl",
    )


def silhouette_shader() -> tuple[gpu.types.GPUShader, bool]:
    """The silhouette method's volume shader and whether it clips: indexed triangles of a mesh's
    vertex buffer (``pos``: xyz, w = 1 in place / 0 at infinity), weight magnitude as a push
    constant.  A backend that refuses the clip-distance writes gets the shader without them (z-pass
    then draws unclipped: the same counts, more fill)."""
    if not _CLIP_SUPPORT:
        try:
            gpu_util.cached_shader("shadow_volume_silhouette", lambda: _silhouette_info(True))
            _CLIP_SUPPORT.append(hasattr(gpu.state, "clip_distances_set"))
        except Exception:
            _CLIP_SUPPORT.append(False)
    if _CLIP_SUPPORT[0]:
        return gpu_util.cached_shader("shadow_volume_silhouette", lambda: _silhouette_info(True)), True
    return gpu_util.cached_shader("shadow_volume_silhouette_noclip", lambda: _silhouette_info(False)), False


def _instanced_info(clip: bool):
    return _counting_info(
        clip,
        (iface.DATA_DEFINES, {"INSTANCE_TEXELS": iface.INSTANCE_TEXELS}),
        iface.INSTANCED_PUSH_CONSTANTS,
        iface.INSTANCED_SAMPLERS,
        ("INT", "code"),
        "shadow_silhouette_instanced_iface",
        "shadow_volume/silhouette_instanced_vert.glsl",
    )


def instanced_shader(clip: bool) -> gpu.types.GPUShader:
    """The instanced silhouette shader (``silhouette_instanced_vert.glsl``): one int code per volume vertex;
    ``clip`` as :func:`silhouette_shader` found the backend (gl_ClipDistance writes)."""
    key = "shadow_volume_silhouette_instanced" + ("" if clip else "_noclip")
    return gpu_util.cached_shader(key, lambda: _instanced_info(clip))


def resolve_shader() -> gpu.types.GPUShader:
    return gpu_util.fullscreen_shader(
        "shadow_volume_resolve",
        "shadow_volume/resolve_frag.glsl",
        defines=iface.RESOLVE_DEFINES,
        typedefs=iface.SAMPLE_BLOCK.glsl(),
        uniform_bufs=[("SampleBlock", "sample_data")],
        push_constants=iface.RESOLVE_PUSH_CONSTANTS,
        samplers=[("FLOAT_2D", name) for name in iface.RESOLVE_SAMPLERS],
        outputs=[("VEC4", "out_visibility")],
    )


def template_batches(shader) -> tuple:
    """all-edges: (edge quad: 4 vertices, 6 indices; caps: 6 vertices) templates, instanced per
    record / triangle."""
    from gpu_extras.batch import batch_for_shader

    quad = batch_for_shader(
        shader, "TRIS", {"corner": [0.0, 1.0, 2.0, 3.0]}, indices=np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    )
    caps = batch_for_shader(shader, "TRIS", {"corner": [float(k) for k in range(6)]})
    return quad, caps


# -- per-mesh GPU data ---------------------------------------------------------------------------------


def data_texture(rows: np.ndarray) -> gpu.types.GPUTexture:
    """(N, 4) values as an RGBA32F texture DATA_WIDTH wide (at least one row)."""
    n = len(rows)
    height = max(1, -(-n // iface.DATA_WIDTH))
    data = np.zeros((height * iface.DATA_WIDTH, 4), np.float32)
    data[:n] = rows
    buf = gpu.types.Buffer("FLOAT", data.size, data.reshape(-1))
    return gpu_util.new_texture((iface.DATA_WIDTH, height), "shadow-volume mesh data", format="RGBA32F", data=buf)


class VolumeMesh(MeshShape):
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
        rows = max(1, -(-self.n_faces // iface.DATA_WIDTH))
        self.signs = gpu_util.new_texture((iface.DATA_WIDTH, rows), "shadow-volume signs", format="R16F")  # s(t)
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


class SilhouetteMesh(SilhouettePlan):
    """``silhouette``: the per-light numpy plan of :class:`.planning.SilhouettePlan` and the mesh's
    vertex buffer: every vertex twice, ``(p, 1)`` at ``i`` and ``(p, 0)`` (extruded to infinity by the
    shader) at ``V + i``, made on first use."""

    def __init__(self, mesh, adj=None):
        adj = build_adjacency(mesh) if adj is None else adj
        super().__init__(mesh, adj)
        self._positions = np.nan_to_num(mesh.positions, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)
        self._vbo = self._vertex_tex = None
        self.bytes = 0

    def vertex_texture(self) -> gpu.types.GPUTexture:
        """The vertices as a data texture (instanced objects' volume vertices fetch them by index)."""
        if self._vertex_tex is None:
            verts = np.zeros((self.n_vertices, 4), np.float32)
            verts[:, :3] = self._positions
            self._vertex_tex = data_texture(verts)
            self.bytes += gpu_util.texture_bytes(self._vertex_tex)
        return self._vertex_tex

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
            self.bytes += pos.nbytes
        return self._vbo
