"""G-buffer pass: albedo, world position and world normal of every pixel, and depth.

Every technique reads these instead of re-rasterising the scene: shadow maps project
the world position into each light, shadow volumes test against the depth, SSAO reads
view-space position and normal, the composite shades from all of it.
"""

from __future__ import annotations

import bpy  # noqa: F401  (Blender first: gpu and mathutils exist only once it is loaded)
import gpu
import mathutils
import numpy as np

from ..core import gpu_util, spatial
from ..core.instances import (
    INSTANCES_PER_ROW,
    TEXELS_PER_INSTANCE,
    matrix_texels,
    outward_closed,
    placed_around,
    visible,
)
from ..core.scene import ALPHA_THRESHOLD
from ..core.shader_iface import Field, PushConstants, Struct, Uniform

MODEL = Uniform("MAT4", "model", "raw mesh coordinates -> world")
IMAGE_MODE = Uniform("INT", "image_mode", "0: base_color, 1: image bilinear, 2: image closest texel, 3: vertex colours")
"""The push constants of every surface draw (see :func:`add_surface_stage`) that mean the same in each: the
vertex stage's model matrix and the albedo's source."""

PUSH_CONSTANTS = PushConstants(
    Uniform("VEC3", "base_color", "albedo, or the checker's light squares"),
    Uniform("VEC3", "checker_dark", "albedo of the checker's dark squares"),
    MODEL,
    Uniform("FLOAT", "checker_size", "checker square side in local units (0: plain base_color)"),
    IMAGE_MODE,
    Uniform("INT", "surface", "SURFACE_PLAIN, SURFACE_HOLDOUT, or k >= 1: emits emission_data.emission[k]"),
    Uniform("FLOAT", "alpha_clip", "cut where alpha_tex's opacity at the UVs is below this (0: no cut)"),
)
"""The G-buffer pass's per-object settings, one push constant each: all 128 of Blender's 128 bytes in this
order (model first would count 136, see gpu_util.push_constant_bytes)."""

SURFACE_PLAIN, SURFACE_HOLDOUT = 0, -1
"""Surface codes in the normal target's w: a plain surface, a holdout (occludes, casts shadows, shows
as alpha 0); k >= 1 an emitting material, the k-th entry of the frame's emission table."""
MAX_EMITTERS = 256
"""Distinct emitting materials one frame shades (entry 0 is unused); more are drawn unlit-free, with a warning."""
EMISSION_BLOCK = Struct(
    "EmissionBlock",
    [
        Field(
            "vec4",
            "emission",
            "rgb: linear radiance of emitting material k, added unlit by the composite",
            count=MAX_EMITTERS,
            count_name="MAX_EMITTERS",
        )
    ],
    defines={"MAX_EMITTERS": MAX_EMITTERS, "SURFACE_PLAIN": SURFACE_PLAIN, "SURFACE_HOLDOUT": SURFACE_HOLDOUT},
)
"""The frame's emitting materials, indexed by the surface code the G-buffer writes."""


def interface():
    """The G-buffer vertex stage's outputs (the transparency pass reuses the stage)."""
    return gpu_util.interface(
        "gbuffer_iface",
        ("smooth", "VEC3", "world_pos"),
        ("smooth", "VEC3", "world_nor"),
        ("smooth", "VEC3", "local_pos"),
        ("smooth", "VEC2", "tex_uv"),
        ("smooth", "VEC3", "vertex_color"),
    )


def add_instancing(info, slot: int) -> None:
    """Declare the instanced variant of a vertex stage on ``info``: the ``INSTANCED`` define, the matrix
    texture ``instance_mats`` at sampler ``slot`` and its layout's defines (``base/instance_lib.glsl``,
    which the stage's source must be preceded by)."""
    info.define("INSTANCED")
    info.define("INSTANCES_PER_ROW", str(INSTANCES_PER_ROW))
    info.define("TEXELS_PER_INSTANCE", str(TEXELS_PER_INSTANCE))
    info.sampler(slot, "FLOAT_2D", "instance_mats")


def add_surface_stage(info, instanced: bool = False) -> None:
    """Declare on ``info`` what every surface draw shares (the G-buffer's, the transparency pass's): the
    material samplers (albedo image, opacity texture), the mesh's position, normal, UV and colour in,
    :func:`interface` out, and the vertex stage ``base/gbuffer_vert.glsl`` (``instanced``: its variant that
    reads each instance's matrices, see :func:`add_instancing`)."""
    info.sampler(0, "FLOAT_2D", "albedo_image")
    info.sampler(1, "FLOAT_2D", "alpha_tex")
    info.vertex_in(0, "VEC3", "pos")
    info.vertex_in(1, "VEC3", "nor")
    info.vertex_in(2, "VEC2", "uv")
    info.vertex_in(3, "VEC3", "vcol")
    info.vertex_out(interface())
    if instanced:
        add_instancing(info, 2)
        info.vertex_source(gpu_util.shader_source("base/instance_lib.glsl", "base/gbuffer_vert.glsl"))
    else:
        info.vertex_source(gpu_util.shader_source("base/gbuffer_vert.glsl"))


def instance_texture(matrices: np.ndarray) -> gpu.types.GPUTexture:
    """The matrix texture of one instanced draw (RGBA32F, see :func:`~shadow_addon.core.instances.matrix_texels`);
    freed with the last reference to it."""
    texels = matrix_texels(matrices)
    flat = texels.reshape(-1)
    data = gpu.types.Buffer("FLOAT", flat.size, flat)
    return gpu_util.new_texture((texels.shape[1], texels.shape[0]), "instance matrices", format="RGBA32F", data=data)


def shader(instanced: bool = False) -> gpu.types.GPUShader:
    """The G-buffer shader; ``instanced``: the variant that draws every instance of an object in one draw."""

    def build():
        info = gpu.types.GPUShaderCreateInfo()
        info.typedef_source(gpu_util.VIEW_BLOCK_GLSL)
        info.uniform_buf(0, "ViewBlock", "view_data")
        for pc in PUSH_CONSTANTS:
            info.push_constant(*pc)
        add_surface_stage(info, instanced)
        info.fragment_out(0, "VEC4", "out_albedo")
        info.fragment_out(1, "VEC4", "out_position")
        info.fragment_out(2, "VEC4", "out_normal")
        info.fragment_source(
            gpu_util.shader_source("base/surface_lib.glsl", "base/alpha_lib.glsl", "base/gbuffer_frag.glsl")
        )
        return info

    return gpu_util.cached_shader("gbuffer_instanced" if instanced else "gbuffer", build)


class GBuffer:
    """The render targets of one frame size; reused while the size stays the same."""

    def __init__(self, width: int, height: int):
        self.width, self.height = width, height
        self.albedo = gpu_util.new_texture((width, height), "G-buffer albedo", format="RGBA16F")
        self.position = gpu_util.new_texture((width, height), "G-buffer position", format="RGBA32F")
        self.normal = gpu_util.new_texture((width, height), "G-buffer normal", format="RGBA16F")
        self.depth = gpu_util.new_texture((width, height), "G-buffer depth", format="DEPTH_COMPONENT32F")
        self.framebuffer = gpu.types.GPUFrameBuffer(
            depth_slot=self.depth, color_slots=(self.albedo, self.position, self.normal)
        )
        self.emitters: list = []  # this frame's emission table, entry k = surface code k (see draw_scene)
        self.emission_ubo = None
        self._emission_key = None

    def emission_block(self):
        """The uniform buffer of :attr:`emitters` (rebuilt only when the table changes)."""
        key = tuple(self.emitters)
        if self.emission_ubo is None or key != self._emission_key:
            rec = EMISSION_BLOCK.zeros()
            for k, rgb in enumerate(self.emitters, start=1):
                rec["emission"][k, :3] = rgb
            self.emission_ubo = gpu.types.GPUUniformBuf(rec.tobytes())
            self._emission_key = key
        return self.emission_ubo

    def bytes(self) -> int:
        return sum(gpu_util.texture_bytes(t) for t in (self.albedo, self.position, self.normal, self.depth))

    def free(self):
        self.framebuffer = self.albedo = self.position = self.normal = self.depth = self.emission_ubo = None


_DUMMY_IMAGE: list = []


def dummy_image() -> gpu.types.GPUTexture:
    """A 1x1 texture bound when a material has no image (a sampler must always be bound)."""
    if not _DUMMY_IMAGE:
        data = gpu.types.Buffer("FLOAT", 4, [1.0, 1.0, 1.0, 1.0])
        _DUMMY_IMAGE.append(gpu.types.GPUTexture((1, 1), format="RGBA16F", data=data))
    return _DUMMY_IMAGE[0]


def draw_scene(sh, resources, scene, instanced=None, view_proj=None, eye=None, facing=None) -> list:
    """Draw every object with ``sh``, one draw per material: colour or image, the checker floor, or the
    mesh's vertex colours (an OBJ's ``v x y z r g b``, a Blender colour attribute) when it has no
    material or its material reads them (push constants ``model``, ``base_color``, ``checker_size``,
    ``checker_dark``, ``image_mode``, ``surface``).  Returns the emission table: the linear radiance
    of each distinct emitting material, entry k - 1 for surface code k.

    An instanced object (``SceneObject.instances``) is drawn with the shader ``instanced`` (its variant of
    ``sh``, bound with the same view block), one draw per material for all its instances that the clip
    volume of ``view_proj`` (world -> clip; None: all) can hold, back faces culled when the mesh is closed
    and ``eye`` (camera position, distance to its near plane's corners) is outside every instance's box;
    ``resources.stats`` counts the instances drawn and culled (``gbuffer_instances_drawn`` / ``_culled``).

    ``facing`` ``(eye point, None)`` (perspective) or ``(None, view direction)`` (orthographic), world: a big mesh
    whose back faces are culled is drawn without its chunks that face wholly away (:func:`_facing_ranges`)."""
    emitters: dict[tuple, int] = {}
    try:
        for obj in scene.objects:
            if obj.instances is not None:
                _draw_instanced(sh, instanced, resources, obj, view_proj, emitters, eye, facing)
                continue
            cull = _cullable(resources, obj, eye)
            resources.stats["gbuffer_back_culled"] += int(cull)
            gpu.state.face_culling_set("BACK" if cull else "NONE")
            ranges = _facing_ranges(resources, obj, facing) if cull and facing is not None else None
            _draw_object(sh, resources, obj, obj.matrix, emitters, ranges=ranges)
    finally:
        gpu.state.front_facing_set(False)
        gpu.state.face_culling_set("NONE")
    return list(emitters)


CULL_TRIANGLES = 65536
"""A single-placement mesh with at least this many triangles is drawn with its back faces culled where that
changes no pixel (see :func:`_cullable`); below, the check would cost more than the triangles it saves."""


def _outward(resources, mesh) -> bool:
    """:func:`~shadow_addon.core.instances.outward_closed`, once per mesh content."""
    return resources.cache("gbuffer_outward", mesh.key, lambda: [outward_closed(mesh)])[0]


def _cullable(resources, obj, eye) -> bool:
    """Whether a single-placement object's back faces can be left out: a big mesh (:data:`CULL_TRIANGLES`),
    closed and facing out, with the camera (and its near plane's reach) outside its world box, so every back
    face is behind a front face of it (2M triangles: about half the rasterising)."""
    if eye is None or len(obj.mesh.triangles) < CULL_TRIANGLES or not _outward(resources, obj.mesh):
        return False
    box = obj.world_box()
    if box is None:
        return False
    p, pad = np.asarray(eye[0], np.float64), float(eye[1])
    return not bool(np.all(p > box[0] - pad) and np.all(p < box[1] + pad))


def _facing_ranges(resources, obj, facing) -> dict:
    """Per material group of a big mesh (:data:`~shadow_addon.core.spatial.CONE_MIN_TRIANGLES`), the triangle
    ranges of its batch (Morton order, ``Resources.triangle_order``) whose chunks do not face wholly away from the
    eye (:func:`~shadow_addon.core.spatial.back_facing`, in mesh coordinates: facing is invariant under the model
    matrix, a mirroring one included); groups absent draw whole.  Only where back faces are culled: every triangle
    left out is one the GPU would have dropped (``stats["gbuffer_chunks_culled"]`` counts them by chunk)."""
    out = {}
    inv = np.linalg.inv(obj.matrix)
    point, direction = facing
    eye = None if point is None else inv[:3, :3] @ np.asarray(point, np.float64) + inv[:3, 3]
    direction = None if direction is None else inv[:3, :3] @ np.asarray(direction, np.float64)
    for index, tris in obj.mesh.material_groups:
        if len(tris) < spatial.CONE_MIN_TRIANGLES:
            continue

        def build(index=index, tris=tris):
            ordered = resources.triangle_order(obj.mesh, index, tris)
            return spatial.chunk_cones(obj.mesh.positions[obj.mesh.triangles[ordered]])

        cones = resources.cache("gbuffer_cones", f"{obj.mesh.key}/{index}", build)
        away = spatial.back_facing(cones, eye, direction)
        resources.stats["gbuffer_chunks_culled"] += int(away.sum())
        out[index] = spatial.chunk_ranges(~away, len(tris))
    return out


def _welded(mesh, tris) -> tuple[dict, np.ndarray]:
    """``(attributes, (T, 3) int32 indices)`` of the triangles ``tris``: corners with the same position, normal, UV
    and colour welded into one vertex."""
    n = len(tris) * 3
    corners = mesh.positions[mesh.triangles[tris]].reshape(-1, 3)
    normals = mesh.corner_normals[tris].reshape(-1, 3)
    uvs = mesh.uvs[tris].reshape(-1, 2) if mesh.uvs is not None else np.zeros((n, 2))
    if mesh.corner_colors is not None:
        vcol = mesh.corner_colors[tris].reshape(-1, 3)
    elif mesh.colors is not None:
        vcol = mesh.colors[mesh.triangles[tris]].reshape(-1, 3)
    else:
        vcol = np.ones((n, 3))
    rows = np.concatenate([corners, normals, uvs, vcol], axis=1).astype(np.float32)
    verts, inverse = np.unique(rows, axis=0, return_inverse=True)
    attrs = {"pos": verts[:, 0:3], "nor": verts[:, 3:6], "uv": verts[:, 6:8], "vcol": verts[:, 8:11]}
    return {k: np.ascontiguousarray(v) for k, v in attrs.items()}, inverse.reshape(-1, 3).astype(np.int32)


def _welded_vertices(sh, mesh, tris) -> tuple:
    """``(vertex buffer, (T, 3) indices)`` of :func:`_welded` for ``sh``'s vertex format (:func:`bin_batches`)."""
    attrs, inverse = _welded(mesh, tris)
    fmt = gpu.types.GPUVertFormat()  # (as gpu_extras.batch_for_shader makes it, but kept apart from the batch)
    for name, _type in sh.attrs_info_get():
        fmt.attr_add(id=name, comp_type="F32", len=attrs[name].shape[1], fetch_mode="FLOAT")
    vbo = gpu.types.GPUVertBuf(fmt, len(attrs["pos"]))
    for name, values in attrs.items():
        vbo.attr_fill(name, values)
    return vbo, inverse


def _welded_buffer(sh, resources, mesh, index: int, tris) -> tuple:
    """:func:`_welded_vertices` of one material group, once per mesh content (kind ``gbuffer_welded_vertices``): the
    vertex buffer that :func:`indexed_batches` and every direction bin of :func:`bin_batches` index."""
    return resources.cache(
        "gbuffer_welded_vertices",
        f"{mesh.key}/{index}",
        lambda: _welded_vertices(sh, mesh, tris),
        len(tris) * 3 * (3 + 3 + 2 + 3) * 4,  # at most: float32 attributes per corner (not seen from Python)
    )


def _index_batch(vbo, indices: np.ndarray):
    """A triangle batch of ``vbo`` drawing the (K, 3) ``indices``."""
    elem = gpu.types.GPUIndexBuf(type="TRIS", seq=np.ascontiguousarray(indices, np.int32))
    return gpu.types.GPUBatch(type="TRIS", buf=vbo, elem=elem)


def indexed_batches(sh, resources, mesh) -> list:
    """:meth:`Resources.gbuffer_batches` as indexed batches: corners with the same position, normal, UV and
    colour welded into one vertex (kind ``gbuffer_indexed_batch``, over :func:`_welded_buffer`).  The same triangles
    with the same corner values, so the same pixels; a smooth mesh runs its vertex stage on about a sixth of the
    corners, which is what an instanced draw of many copies spends its time on (llvmpipe: seconds at 10,000
    copies)."""
    out = []
    for index, tris in mesh.material_groups:
        vbo, inverse = _welded_buffer(sh, resources, mesh, index, tris)
        batch = resources.cache(
            "gbuffer_indexed_batch", f"{mesh.key}/{index}", lambda v=vbo, i=inverse: _index_batch(v, i), len(tris) * 12
        )
        out.append((index, batch))
    return out


def _draw_object(sh, resources, obj, model: np.ndarray, emitters: dict, draw=None, batches=None, ranges=None) -> None:
    """One object's draws (one per material) with the model matrix ``model``; ``draw(batch)`` draws one
    (default ``batch.draw(sh)``), ``batches`` are its batches (default ``resources.gbuffer_batches``);
    ``ranges`` (material index -> ``[[first triangle, triangles], ...]``): draw only those of a group."""
    # a mirroring matrix (negative determinant) turns the outside's winding clockwise on
    # screen: swap which winding is "front" so gl_FrontFacing still means "outside"
    gpu.state.front_facing_set(bool(np.linalg.det(obj.matrix[:3, :3]) < 0))
    sh.uniform_float("model", mathutils.Matrix(model.tolist()))
    sh.uniform_float("checker_dark", tuple(obj.checker_colors[1]))
    sh.uniform_float("checker_size", float(obj.checker))
    for index, batch in batches if batches is not None else resources.gbuffer_batches(sh, obj.mesh):
        mat = obj.material(index)
        if mat is not None and mat.blend == "blend":
            _surface_code(obj, mat, emitters)  # its emission goes in the table the transparency pass reads
            continue  # drawn over the composite by the transparency pass
        bind_alpha(sh, resources, mat)
        bind_albedo(sh, resources, obj, mat)
        sh.uniform_int("surface", _surface_code(obj, mat, emitters))
        if ranges is not None and index in ranges:
            for first, count in ranges[index]:  # (a non-indexed batch: 3 vertices per triangle)
                batch.draw_range(sh, elem_start=3 * first, elem_count=3 * count)
        elif draw is None:
            batch.draw(sh)
        else:
            draw(batch)


def _draw_instanced(sh, ish, resources, obj, view_proj, emitters: dict, eye=None, facing=None) -> None:
    """Every visible instance of ``obj`` in one draw per material with the instanced shader ``ish`` (its
    instances share one handedness: ``group_instances`` groups by the determinant's sign)."""
    if ish is None:
        raise ValueError(f"object {obj.name!r} is instanced: draw_scene needs the instanced shader")
    keep = visible(obj, view_proj) if view_proj is not None else np.arange(obj.count)
    resources.stats["gbuffer_instances_drawn"] += len(keep)
    resources.stats["gbuffer_instances_culled"] += obj.count - len(keep)
    if len(keep) == 0:
        return
    # a closed mesh seen from outside every instance (the near plane cutting none): its back faces are
    # always behind its front faces, so they are not rasterised (the same pixels, about half the triangles)
    cull = eye is not None and _outward(resources, obj.mesh) and not placed_around(obj, eye[0], eye[1])
    binned = cull and facing is not None and facing[0] is not None and len(obj.mesh.triangles) >= BIN_TRIANGLES
    sets = _instance_bins(resources, obj, keep, facing[0]) if binned else [(None, keep)]
    try:
        gpu.state.face_culling_set("BACK" if cull else "NONE")
        for b, rows in sets:
            tex = instance_texture(obj.instances[rows])
            ish.bind()
            ish.uniform_sampler("instance_mats", tex)
            count = len(rows)

            def draw(batch, n=count):
                batch.draw_instanced(ish, instance_start=0, instance_count=n)

            if b is None:  # not binned: the mesh's indexed batches
                batches = indexed_batches(ish, resources, obj.mesh)
            else:
                batches = bin_batches(ish, resources, obj.mesh, b)
                resources.stats["gbuffer_bins_drawn"] += int(b >= 0)
            _draw_object(ish, resources, obj, np.eye(4), emitters, draw, batches)
    finally:
        gpu.state.face_culling_set("NONE")
    sh.bind()


BIN_TRIANGLES = 256
"""An instanced mesh with at least this many triangles, culled, is drawn by direction bins (:func:`_instance_bins`)."""


def _instance_bins(resources, obj, rows: np.ndarray, eye) -> list:
    """``[(bin, instance rows), ...]``: the instances ``rows`` of ``obj`` sorted by the bin of the direction from their
    mesh's centre to the eye, in mesh coordinates (:func:`~shadow_addon.core.spatial.direction_bins`); those nearer
    than :data:`~shadow_addon.core.spatial.BIN_FAR` bounding radii go in bin -1 (every triangle, from the bins'
    vertex buffer too).  Each bin draws only the triangles that may face an eye of it (:func:`bin_batches`):
    10,000 spheres of 2,000 triangles leave out about a third of them before the GPU's vertex stage and set-up,
    which drop them anyway."""
    _, c, r = _bin_keep(resources, obj.mesh)
    m = obj.instances[rows]
    ok = np.abs(np.linalg.det(m[:, :3, :3])) > 1e-12  # a flattened instance (no inverse) draws every triangle
    local = np.zeros((len(m), 3))
    rel = (np.asarray(eye, np.float64) - m[ok, :3, 3])[..., None]
    local[ok] = np.linalg.solve(m[ok, :3, :3], rel)[..., 0] - c
    far = ok & (np.linalg.norm(local, axis=1) >= spatial.BIN_FAR * max(r, 1e-12))
    bins = np.where(far, spatial.direction_bins(local), -1)
    order = np.argsort(bins, kind="stable")
    edges = np.flatnonzero(np.diff(bins[order])) + 1
    return [(int(bins[order[g[0]]]), rows[order[g]]) for g in np.split(np.arange(len(order)), edges) if len(g)]


def _bin_keep(resources, mesh) -> tuple:
    """``(spatial.bin_triangles of the mesh, its box centre, the bounding radius about it)``, once per mesh content
    (kind ``gbuffer_bin_keep``)."""

    def build():
        lo, hi = mesh.bounds
        c = (lo + hi) / 2.0
        r = float(np.linalg.norm(mesh.positions - c, axis=1).max())
        return spatial.bin_triangles(mesh.positions[mesh.triangles]), c, r

    return resources.cache("gbuffer_bin_keep", mesh.key, build)


def bin_batches(sh, resources, mesh, b: int) -> list:
    """:func:`indexed_batches` of ``mesh`` without the triangles that face away from every eye of bin ``b``
    (:func:`~shadow_addon.core.spatial.bin_triangles`): the same vertex buffer per material group, an index buffer
    per bin (kind ``gbuffer_bin_batch``); bin -1: every triangle (the very batches of :func:`indexed_batches`)."""
    if b < 0:
        return indexed_batches(sh, resources, mesh)
    keep = _bin_keep(resources, mesh)[0]
    out = []
    for index, tris in mesh.material_groups:
        vbo, inverse = _welded_buffer(sh, resources, mesh, index, tris)
        sub = np.flatnonzero(keep[b][tris])
        if len(sub) == 0:
            continue
        batch = resources.cache(
            "gbuffer_bin_batch",
            f"{mesh.key}/{index}/{b}",
            lambda v=vbo, i=inverse, k=sub: _index_batch(v, i[k]),
            len(sub) * 12,
        )
        out.append((index, batch))
    return out


def bind_albedo(sh, resources, obj, mat) -> None:
    """The albedo of one draw (``base_color``, ``image_mode``, ``albedo_image``): the checker, the
    material's colour or image, or the mesh's own vertex colours where no material (or a material that
    reads them) and no checker says otherwise.  The G-buffer and the transparency pass both draw with it."""
    if obj.checker > 0:
        base, image = obj.checker_colors[0], None
    else:
        base, image = (mat.color, mat.image) if mat is not None else (obj.color, None)
    sh.uniform_float("base_color", tuple(base))
    if image is not None:
        sh.uniform_int("image_mode", 2 if image.interpolation == "Closest" else 1)
        sh.uniform_sampler("albedo_image", resources.image_texture(image))
    else:
        has_colors = obj.mesh.colors is not None or obj.mesh.corner_colors is not None
        own = (mat is None or mat.vertex_colors) and obj.checker <= 0 and has_colors
        sh.uniform_int("image_mode", 3 if own else 0)
        sh.uniform_sampler("albedo_image", dummy_image())


def emission_key(mat) -> tuple:
    """How the emission table tells emitting materials apart: their linear radiance."""
    return tuple(float(v) for v in mat.emission)


def bind_alpha(sh, resources, mat) -> None:
    """The cut-out of one draw: ``alpha_clip`` and ``alpha_tex`` (a material with an alpha image that
    is not opaque cuts at scene.ALPHA_THRESHOLD), or no cut."""
    if mat is not None and mat.shadow_cutout:
        sh.uniform_float("alpha_clip", ALPHA_THRESHOLD)
        sh.uniform_sampler("alpha_tex", resources.image_texture(mat.alpha_image))
    else:
        sh.uniform_float("alpha_clip", 0.0)
        sh.uniform_sampler("alpha_tex", dummy_image())


def _surface_code(obj, mat, emitters: dict) -> int:
    """The surface code of one draw (see SURFACE_PLAIN), adding an emitting material to ``emitters``."""
    if obj.holdout:
        return SURFACE_HOLDOUT
    if mat is None or not mat.emits:
        return SURFACE_PLAIN
    rgb = emission_key(mat)
    if rgb not in emitters:
        if len(emitters) >= MAX_EMITTERS - 1:
            return SURFACE_PLAIN
        emitters[rgb] = len(emitters) + 1
    return emitters[rgb]


def run(gbuf: GBuffer, resources, scene, view_ubo, view=None) -> None:
    """Draw the G-buffer; instanced objects' instances are culled against ``view``'s frustum (None: none
    culled)."""
    from .shadow_map.enclosure import near_reach

    sh = shader()
    ish = None
    if any(o.instances is not None for o in scene.objects):
        ish = shader(instanced=True)
        ish.bind()
        ish.uniform_block("view_data", view_ubo)
    view_proj = None if view is None else np.asarray(view.proj_matrix, np.float64) @ view.view_matrix
    eye = None if view is None else near_reach(view)  # (camera position, reach of its near plane)
    facing = None
    if view is not None:
        facing = (view.position, None) if view.is_perspective else (None, -np.asarray(view.view_matrix)[2, :3])
    with gbuf.framebuffer.bind():
        gpu.state.viewport_set(0, 0, gbuf.width, gbuf.height)
        gbuf.framebuffer.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        with gpu_util.draw_state(depth_test="LESS_EQUAL", depth_write=True):
            sh.bind()
            sh.uniform_block("view_data", view_ubo)
            gbuf.emitters = draw_scene(sh, resources, scene, ish, view_proj, eye, facing)
