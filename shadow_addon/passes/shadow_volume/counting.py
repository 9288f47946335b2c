"""Shadow volumes, the GPU passes of one light (sample): counting the volumes, resolving the count.

Counting without a stencil: volume faces add +-weight into an R32F target with additive blending,
compared in the fragment stage against the G-buffer world position (``volume_frag.glsl``).

- :func:`draw_silhouettes`: the silhouette method draws the triangles :func:`.planning.plan_silhouettes`
  found, one indexed draw per weight, z-pass (clipped) or z-fail per object;
- :func:`draw_all_edges`: the all-edges method runs the face-sign pass (:func:`face_signs`) and
  instances every edge record and caster triangle;
- :func:`count_pass` clears a target and draws every caster's volumes into it;
- :func:`resolve` turns a count into (a share of) the light's visibility layer.

Every function takes the frame's :class:`.frame.VolumeFrame`.
"""

from __future__ import annotations

import bpy  # noqa: F401  (Blender first: gpu exists only once it is loaded)
import gpu
import numpy as np

from ...core import gpu_util
from . import interface as iface
from .frame import VolumeFrame
from .instanced import InstancedVolumes, instance_texels
from .planning import CLIP_PLANES, Caster, CasterVolumes, LightParams, in_reach, light_params

PACK = 4
"""Light samples counted into one soft-shadow count target (RGBA32F, a channel each, chosen by the colour
mask) and resolved together: the resolve's per-pixel total of the samples' weights, and the full-screen pass
itself, come once for four samples (2M triangles, a sun and a spot of 8 samples each: the resolves of an F12
239 -> 66 ms)."""

KEPT_INSTANCED_SETS = 4
"""Vertex buffers of an instanced caster's instance sets (z-pass / z-fail selections) kept per light sample."""


def begin() -> None:
    """The volume passes' fixed state: no depth test or writes, no culling (both windings count)."""
    gpu.state.depth_test_set("NONE")
    gpu.state.depth_mask_set(False)
    gpu.state.face_culling_set("NONE")
    gpu.state.point_size_set(1.0)


def volume_ubo(f: VolumeFrame, caster: Caster, light_index: int, params: LightParams, mode: int, clip=None):
    """The uniform block of one caster and light in one counting mode (``clip``: world planes), kept
    by the technique under (object index, light index, mode)."""
    obj = caster.obj
    data = iface.volume_block(
        mvp=f.vp @ obj.matrix,
        depth_obj=-(f.view.view_matrix @ obj.matrix)[2],
        depth_world=f.depth_world,
        light=params.light_obj,
        plane_tolerance=params.tolerance,
        orientation=params.orientation,
        depth_bias=f.bias,
        count_mode=mode,
        edge_records=caster.mesh.n_records,
        front_only=params.front,
        clip_planes=None if clip is None else clip @ obj.matrix,
    )
    return f.ubo((caster.index, light_index, mode), data)


# -- silhouette ------------------------------------------------------------------------------------


def draw_silhouettes(f: VolumeFrame, light_index: int, volumes: list[CasterVolumes], fog: bool) -> None:
    """The planned volume triangles of every caster, one draw per weight magnitude."""
    sh, pcs = f.shader, iface.SILHOUETTE_PUSH_CONSTANTS
    for v in volumes:
        if isinstance(v, InstancedVolumes):
            draw_instanced(f, light_index, v, fog)
            continue
        if not v.groups:
            continue
        mode = iface.COUNT_FOG if fog else (iface.COUNT_ZPASS if v.zpass else iface.COUNT_ZFAIL)
        clipped = mode == iface.COUNT_ZPASS and f.clip is not None
        if f.can_clip:
            gpu.state.clip_distances_set(CLIP_PLANES if clipped else 0)
        sh.bind()
        sh.uniform_block("vol", volume_ubo(f, v.caster, light_index, v.params, mode, f.clip if clipped else None))
        sh.uniform_sampler("g_position", f.gbuf.position)
        for weight, batch in group_batches(f, v).items():
            gpu_util.set_push_constants(sh, pcs, pcs.values(group_weight=float(weight)))
            batch.draw(sh)
            f.figures.draws[light_index] += not fog


def group_batches(f: VolumeFrame, v: CasterVolumes) -> dict:
    """weight -> GPUBatch of ``v.groups`` (empty groups left out); kept on ``v.light_space`` (when the
    technique keeps it between frames) for the z-pass or z-fail set, so a camera-only redraw uploads nothing."""
    ls = v.light_space
    caps = not v.zpass
    if ls is not None and caps in ls.batches:
        return ls.batches[caps]
    vbo = v.caster.mesh.vertex_buffer()
    batches = {
        weight: gpu.types.GPUBatch(type="TRIS", buf=vbo, elem=gpu.types.GPUIndexBuf(type="TRIS", seq=tris))
        for weight, tris in v.groups.items()
        if len(tris)
    }
    f.batches_built += len(batches)
    if ls is not None:
        ls.batches[caps] = batches
    return batches


# -- instanced ---------------------------------------------------------------------------------------


def _instance_texture(f: VolumeFrame, v: InstancedVolumes):
    """The instances' mvp, depth row, light and clip planes (mesh coordinates) as an RGBA32F texture."""
    c = v.caster
    texels = instance_texels(
        f.vp, f.view.view_matrix, c.matrices, v.light_space.lights.light_obj, f.clip, iface.INSTANCE_TEXELS,
        iface.DATA_WIDTH,
    )  # fmt: skip
    buf = gpu.types.Buffer("FLOAT", texels.size, texels.reshape(-1))
    return gpu_util.new_texture(texels.shape[1::-1], "shadow-volume instances", format="RGBA32F", data=buf)


def instanced_batch(f: VolumeFrame, v: InstancedVolumes, caps: bool):
    """The indexed batch of every instance's silhouette quads (``caps`` False: z-pass draws ranges of it) or
    of the z-fail instance set with its caps, kept on the light-space volumes (the z-fail one for the last
    few sets): a camera-only redraw that keeps the z-fail set uploads nothing."""
    ls = v.light_space
    key = (True, v.zfail.tobytes()) if caps else (False,)
    if key in ls.batches:
        return ls.batches[key]
    codes = np.concatenate([ls.quads(v.zfail), ls.caps(v.zfail)]) if caps else ls.codes.reshape(-1, 3)
    batch = None
    if codes.size:  # indexed: a vertex shared by neighbouring quads (and caps) is shaded once
        unique, corners = np.unique(codes.reshape(-1), return_inverse=True)
        fmt = gpu.types.GPUVertFormat()
        fmt.attr_add(id="code", comp_type="I32", len=1, fetch_mode="INT")
        vbo = gpu.types.GPUVertBuf(fmt, len(unique))
        vbo.attr_fill("code", unique.astype(np.int32))
        elem = gpu.types.GPUIndexBuf(type="TRIS", seq=corners.reshape(-1, 3).astype(np.int32))
        batch = gpu.types.GPUBatch(type="TRIS", buf=vbo, elem=elem)
    ls.batches[key] = batch
    while len(ls.batches) > KEPT_INSTANCED_SETS:
        ls.batches.pop(next(k for k in ls.batches if k[0]))
    f.batches_built += 1
    return batch


def draw_instanced(f: VolumeFrame, light_index: int, v: InstancedVolumes, fog: bool) -> None:
    """One instanced caster's volumes: one draw for its z-pass instances (clipped), one for its z-fail ones."""
    sh = f.instanced
    tex = None
    for caps, sel in ((False, v.runs), (True, v.zfail)):
        if not len(sel):
            continue
        batch = instanced_batch(f, v, caps)
        if batch is None:
            continue
        if tex is None:
            tex = _instance_texture(f, v)
        mode = iface.COUNT_FOG if fog else (iface.COUNT_ZFAIL if caps else iface.COUNT_ZPASS)
        if f.can_clip:
            gpu.state.clip_distances_set(CLIP_PLANES if mode == iface.COUNT_ZPASS and f.clip is not None else 0)
        data = iface.volume_block(
            mvp=np.eye(4), depth_obj=np.zeros(4), depth_world=f.depth_world, light=np.zeros(4), plane_tolerance=0.0,
            orientation=1.0, depth_bias=f.bias, count_mode=mode, edge_records=0, front_only=False,
        )  # fmt: skip
        sh.bind()
        sh.uniform_block("vol", f.ubo((v.caster.index, light_index, mode), data))
        for name, t in zip(iface.INSTANCED_SAMPLERS, (f.gbuf.position, v.caster.mesh.vertex_texture(), tex)):
            sh.uniform_sampler(name, t)
        pcs = iface.INSTANCED_PUSH_CONSTANTS
        gpu_util.set_push_constants(sh, pcs, pcs.values(n_vertices=v.caster.mesh.n_vertices))
        if caps:
            batch.draw(sh)
            f.figures.draws[light_index] += not fog
            continue
        for a, b in v.runs:  # 2 triangles (6 indices) per quad
            batch.draw_range(sh, elem_start=6 * int(a), elem_count=6 * int(b - a))
        f.figures.draws[light_index] += 0 if fog else len(v.runs)


# -- all-edges -------------------------------------------------------------------------------------


def face_signs(f: VolumeFrame, caster: Caster, light_index: int, params: LightParams) -> None:
    """s(t) of every face of this object for this light, into its mesh's sign texture.

    Run right before the object's own volumes: objects that share a mesh (Blender's
    duplicates) share the texture, and each needs its own signs."""
    vm = caster.mesh
    gpu.state.blend_set("NONE")
    gpu.state.color_mask_set(True, True, True, True)
    with vm.sign_fb.bind():
        gpu.state.viewport_set(0, 0, vm.signs.width, vm.signs.height)
        f.signer.bind()
        f.signer.uniform_block("vol", volume_ubo(f, caster, light_index, params, iface.COUNT_ZFAIL))
        f.signer.uniform_sampler("planes", vm.planes)
        vm.sign_points(f.signer).draw(f.signer)


def draw_all_edges(f: VolumeFrame, light_index: int, light, fog: bool, mask=(True,) * 4, reach=None) -> list:
    """Every edge record and caster triangle of every caster, instanced; signs from a GPU pass; ``mask``: the
    count target's channels written; only the casters :func:`.planning.in_reach` of ``reach`` are drawn.  Returns
    the casters drawn."""
    sh, (quad, caps) = f.shader, f.template
    pcs = iface.VOLUME_PUSH_CONSTANTS
    casters = in_reach([c for c in f.casters if c.mesh.n_instances], light if reach is None else reach)
    for c in casters:
        vm = c.mesh
        params = light_params(vm, c.obj.matrix, light, f.settings["casters"])
        f.figures.modes.add("front" if params.front else "both")
        face_signs(f, c, light_index, params)
        gpu.state.viewport_set(0, 0, *f.size)
        gpu.state.blend_set("ADDITIVE_PREMULT")
        gpu.state.color_mask_set(*mask)
        sh.bind()
        sh.uniform_block("vol", volume_ubo(f, c, light_index, params, iface.COUNT_FOG if fog else iface.COUNT_ZFAIL))
        for name, tex in zip(iface.VOLUME_SAMPLERS, (vm.vertices, vm.signs, vm.triangles, vm.records)):
            sh.uniform_sampler(name, tex)
        sh.uniform_sampler("g_position", f.gbuf.position)
        if vm.n_records:
            gpu_util.set_push_constants(sh, pcs, pcs.values(instance_offset=0))
            quad.draw_instanced(sh, instance_start=0, instance_count=vm.n_records)
        if vm.n_instances > vm.n_records:
            gpu_util.set_push_constants(sh, pcs, pcs.values(instance_offset=vm.n_records))
            caps.draw_instanced(sh, instance_start=0, instance_count=vm.n_instances - vm.n_records)
    return casters


def _all_edges_figures(f: VolumeFrame, light_index: int, casters: list) -> None:
    fig, meshes = f.figures, [c.mesh for c in casters]
    fig.counting[light_index].add("z-fail")
    fig.draws[light_index] += 3 * sum(vm.n_instances > 0 for vm in meshes)
    fig.quads[light_index] += sum(vm.n_records for vm in meshes)
    fig.caps[light_index] += sum(2 * (vm.n_instances - vm.n_records) for vm in meshes)


# -- one pass --------------------------------------------------------------------------------------


def count_pass(f: VolumeFrame, fb, light_index: int, light, fog: bool, volumes=None, channel=None, reach=None) -> None:
    """Clear ``fb`` and add every caster's volume faces into it (``fog``: the debug fog count).

    ``volumes``: the silhouette method's plan for ``light``; all-edges plans on the GPU and leaves out the
    casters :func:`.planning.out_of_reach` of ``reach`` (the real light of the sample ``light``; None: itself).
    ``channel``: soft shadows' packed target (:data:`PACK`): only that channel is written, and only channel 0's
    pass clears."""
    mask = (True,) * 4 if channel is None else tuple(c == channel for c in range(4))
    with fb.bind():
        gpu.state.viewport_set(0, 0, *f.size)
        if not channel:
            fb.clear(color=(0.0, 0.0, 0.0, 0.0))
        try:
            if f.silhouette:
                gpu.state.blend_set("ADDITIVE_PREMULT")
                gpu.state.color_mask_set(*mask)
                try:
                    draw_silhouettes(f, light_index, volumes, fog)
                finally:
                    if f.can_clip:
                        gpu.state.clip_distances_set(0)
            else:
                drawn = draw_all_edges(f, light_index, light, fog, mask, reach)
                if not fog:
                    _all_edges_figures(f, light_index, drawn)
        finally:
            gpu.state.color_mask_set(True, True, True, True)
            gpu.state.blend_set("NONE")


_NO_SAMPLES: dict = gpu_util.register_cache("shadow_volume.no_samples", {})


def _no_samples():
    """An empty SampleBlock (a uniform block must be bound; hard shadows read none of it)."""
    if "ubo" not in _NO_SAMPLES:
        _NO_SAMPLES["ubo"] = gpu.types.GPUUniformBuf(iface.SAMPLE_BLOCK.zeros().tobytes())
    return _NO_SAMPLES["ubo"]


def sample_block(light, points) -> gpu.types.GPUUniformBuf:
    """The SampleBlock of one light's sample lights ``points`` (``lightshape.sample_lights``)."""
    rec = iface.SAMPLE_BLOCK.zeros()
    if light.type == "sun":
        rec["kind"] = iface.SAMPLE_KIND["direction"]
        rec["points"][: len(points), :3] = [-p.direction for p in points]
    else:
        rec["kind"] = iface.SAMPLE_KIND["area" if light.type == "area" else "sphere"]
        rec["points"][: len(points), :3] = [p.position for p in points]
    rec["emit_axis"][:3] = light.direction
    rec["count"] = len(points)
    return gpu.types.GPUUniformBuf(rec.tobytes())


def resolve(
    f: VolumeFrame, counts, target_fb, weight: float, soft: bool, samples=None, index: int = -1, channels: int = 1
) -> None:
    """Count != 0 -> shadowed: write (``soft``: add) ``weight`` where lit into the light's layer; with
    ``samples`` (the light's SampleBlock buffer) the per-pixel shares of samples ``index`` to
    ``index + channels - 1``, whose counts are ``counts``' channels 0.. (:data:`PACK`) instead."""
    sh, pcs = f.resolve, iface.RESOLVE_PUSH_CONSTANTS
    sh.bind()
    gpu_util.set_push_constants(
        sh,
        pcs,
        pcs.values(weight=weight, sample_index=index if samples is not None else -1, channels=channels),
    )
    sh.uniform_block("sample_data", samples if samples is not None else _no_samples())
    sh.uniform_sampler("counts", counts)
    sh.uniform_sampler("g_position", f.gbuf.position)
    sh.uniform_sampler("g_normal", f.gbuf.normal)
    gpu_util.draw_fullscreen(sh, target_fb, f.size, blend="ADDITIVE_PREMULT" if soft else "NONE")
