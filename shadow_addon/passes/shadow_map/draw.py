"""The shadow-map depth pass's draws (GPU side): one slot's map, and the hole check of a culled map.

Both use the depth shader (:func:`.shaders.depth_shader`): the casters' linear distance along the
slot axis, normalised over the slot's near..far range.  What to draw and how to cull is decided
in numpy (:mod:`.slots`, :mod:`.caps`, :mod:`.chunks`).  An instanced caster (``SceneObject.instances``)
is one draw per slot of the instances whose box the slot's frustum can hold, with the instanced variant
of the depth shader (:func:`instanced_depth_shader`).
"""

from __future__ import annotations

import bpy  # noqa: F401  (Blender first: gpu and mathutils exist only once it is loaded)
import gpu
import mathutils
import numpy as np

from ...core import gpu_util
from ...core.instances import box_corners, outside, visible
from .caps import cap_texels
from .chunks import CHUNK_TRIANGLES, chunk_ranges
from .iface import DEPTH_PUSH_CONSTANTS


def instanced_depth_shader() -> gpu.types.GPUShader:
    """The depth shader's instanced variant: the same push constants (``mvp`` and ``axis`` then the slot's
    own), instance ``gl_InstanceID``'s model matrix from the matrix texture ``instance_mats``."""
    from ...core import compat
    from ..gbuffer import add_instancing

    def build():
        info = gpu.types.GPUShaderCreateInfo()
        for pc in DEPTH_PUSH_CONSTANTS:
            info.push_constant(*pc)
        add_instancing(info, 0)
        info.vertex_in(0, "VEC3", "pos")
        info.vertex_out(gpu_util.interface("sm_depth_iface", ("smooth", "FLOAT", "lin_depth")))
        compat.depth_write(info, "ANY")
        info.fragment_out(0, "VEC4", "out_unused")
        info.vertex_source(gpu_util.shader_source("base/instance_lib.glsl", "shadow_map/depth_vert.glsl"))
        info.fragment_source(gpu_util.shader_source("shadow_map/depth_frag.glsl"))
        return info

    return gpu_util.cached_shader("shadow_map_depth_instanced", build)


def in_frustum(objs: list, view_proj: np.ndarray) -> np.ndarray:
    """Per caster of ``objs``, whether the frustum of ``view_proj`` (world -> clip) can hold any of it: a
    single placement's transformed mesh box (all at once, in numpy), an instanced caster's instance boxes
    (:func:`~shadow_addon.core.instances.visible`).  What the depth map of a slot depends on: a caster it
    cannot hold leaves no depth in it."""
    out = np.zeros(len(objs), bool)
    single = [k for k, o in enumerate(objs) if o.instances is None]
    if single:
        lo = np.array([objs[k].mesh.bounds[0] for k in single])
        hi = np.array([objs[k].mesh.bounds[1] for k in single])
        m = np.array([objs[k].matrix for k in single])
        world = np.einsum("nij,nkj->nki", m[:, :3, :3], box_corners(lo, hi)) + m[:, None, :3, 3]
        out[single] = ~outside(world, view_proj)
    for k, o in enumerate(objs):
        if o.instances is not None:
            out[k] = len(visible(o, view_proj)) > 0
    return out


def _draw_instances(dsh, s, o, batch, resources) -> None:
    """Every instance of ``o`` that slot ``s``'s frustum can hold, in one draw (counted in
    ``resources.stats``: ``depth_instances_drawn`` / ``_culled``)."""
    from ..gbuffer import instance_texture

    keep = visible(o, s.view_proj)
    if resources is not None:
        resources.stats["depth_instances_drawn"] += len(keep)
        resources.stats["depth_instances_culled"] += o.count - len(keep)
    if len(keep) == 0:
        return
    tex = instance_texture(o.instances[keep])
    ish = instanced_depth_shader()
    ish.bind()
    _set_slot(ish, s, s.view_proj, s.axis)
    ish.uniform_sampler("instance_mats", tex)
    batch.draw_instanced(ish, instance_start=0, instance_count=len(keep))
    dsh.bind()


def _set_slot(dsh, s, mvp: np.ndarray, axis) -> None:
    values = DEPTH_PUSH_CONSTANTS.values(
        mvp=mathutils.Matrix(mvp.tolist()), axis=tuple(axis), depth_near=s.near, depth_inv_range=1.0 / (s.far - s.near)
    )
    gpu_util.set_push_constants(dsh, DEPTH_PUSH_CONSTANTS, values)


def _draw_cutout(dsh, s, o, resources, mvp: np.ndarray, axis) -> None:
    """One caster with cut-out or see-through materials: each material's triangles with the cut-out
    depth shader (its opacity cut, none for opaque ones; a material that casts no shadow not at all)."""
    from ...core.scene import ALPHA_THRESHOLD
    from ..gbuffer import dummy_image
    from .shaders import cutout_depth_shader

    csh = cutout_depth_shader()
    csh.bind()
    _set_slot(csh, s, mvp, axis)
    gpu.state.face_culling_set("NONE")
    for index, batch in resources.cutout_batches(csh, o.mesh):
        mat = o.material(index)
        if mat is not None and not mat.casts_shadow:
            continue
        cut = mat is not None and mat.shadow_cutout
        csh.uniform_float("alpha_clip", ALPHA_THRESHOLD if cut else 0.0)
        csh.uniform_sampler("alpha_tex", resources.image_texture(mat.alpha_image) if cut else dummy_image())
        batch.draw(csh)
    dsh.bind()


def draw_slot(dsh, s, objs, modes, batches, fb, size, chunks=True, resources=None) -> None:
    """Draw slot ``s``'s map into ``fb``: every caster of ``objs`` with its face culling of ``modes``,
    only the triangle chunks the slot's frustum can hold when ``chunks``; a caster with cut-out
    materials (``SceneObject.shadow_cutout``) per material with its opacity cut (``resources``)."""
    with fb.bind():
        gpu.state.viewport_set(0, 0, size, size)
        fb.clear(depth=1.0)
        gpu.state.viewport_set(*s.viewport(size))
        vp = s.view_proj
        axis = s.axis
        with gpu_util.draw_state(depth_test="LESS", depth_write=True, color_write=False):
            for o, mode in zip(objs, modes):
                m = o.matrix
                flip = np.linalg.det(m[:3, :3]) < 0.0  # a mirroring model matrix turns windings
                gpu.state.face_culling_set(mode)
                gpu.state.front_facing_set(bool(flip))
                a = axis[:3] @ m[:3, :3]
                w = float(axis[:3] @ m[:3, 3] + axis[3])
                if o.instances is not None:  # (group_instances never groups cut-out casters)
                    _draw_instances(dsh, s, o, batches[id(o)][0], resources)
                    continue
                if resources is not None and o.shadow_cutout:
                    _draw_cutout(dsh, s, o, resources, vp @ m, (*a, w))
                    continue
                _set_slot(dsh, s, vp @ m, (*a, w))
                batch, bounds, n_tris = batches[id(o)]
                ranges = chunk_ranges(bounds, vp @ m) if chunks else [[0, len(bounds) * CHUNK_TRIANGLES]]
                if ranges == [[0, len(bounds) * CHUNK_TRIANGLES]]:
                    batch.draw(dsh)
                else:  # only the chunks the slot's frustum can hold: the same depths
                    for first, count in ranges:
                        batch.draw_range(dsh, elem_start=3 * first, elem_count=3 * min(count, n_tris - first))


def caps_show(dsh, s, caps: np.ndarray, size: int, fb) -> bool:
    """Whether any of the world triangles ``caps`` is nearer than the map of slot ``s``; ``fb`` is the
    hole check's target: the slot's layer as depth (not written) and a colour target."""
    from gpu_extras.batch import batch_for_shader

    batch = batch_for_shader(dsh, "TRIS", {"pos": caps.reshape(-1, 3).astype(np.float32)})
    with fb.bind():
        gpu.state.viewport_set(0, 0, size, size)
        fb.clear(color=(0.0, 0.0, 0.0, 0.0))
        gpu.state.viewport_set(*s.viewport(size))
        with gpu_util.draw_state(depth_test="LESS"):
            dsh.bind()
            _set_slot(dsh, s, s.view_proj, s.axis)
            batch.draw(dsh)
        rect = cap_texels(caps, s, size)  # read back only the texels the caps can cover
        if rect is None:
            return False
        seen = fb.read_color(*rect, 1, 0, "FLOAT")
    return bool(np.any(gpu_util.buffer_to_numpy(seen) > 0.0))
