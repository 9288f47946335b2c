"""The shadow-map depth pass's draws (GPU side): one slot's map, and the hole check of a culled map.

Both use the depth shader (:func:`.shaders.depth_shader`): the casters' linear distance along the
slot axis, normalised over the slot's near..far range.  What to draw and how to cull is decided
in numpy (:mod:`.slots`, :mod:`.caps`, :mod:`.chunks`).  An instanced caster (``SceneObject.instances``)
is one draw per slot of the instances whose box the slot's frustum can hold, with the instanced variant
of the depth shader (:func:`instanced_depth_shader`).
"""

from __future__ import annotations

from collections import Counter

import bpy  # noqa: F401  (Blender first: gpu and mathutils exist only once it is loaded)
import gpu
import mathutils
import numpy as np

from ...core import gpu_util
from ...core.instances import box_corners, instance_boxes, outside, visible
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


def _clip_rects(world: np.ndarray, view_proj: np.ndarray) -> np.ndarray:
    """``(N, 4)`` clip-space x, y rectangles (x0, y0, x1, y1) of the boxes ``world`` ``(N, 8, 3)``; unbounded
    (+-inf) where a corner is not in front of the projection's eye (w <= 0: its image has no bound)."""
    clip = np.einsum("ij,nkj->nki", view_proj[:, :3], world) + view_proj[:, 3]
    w = clip[..., 3]
    ahead = (w > 1e-9).all(axis=1)
    xy = clip[..., :2] / np.where(w > 1e-9, w, 1.0)[..., None]
    rects = np.concatenate([xy.min(axis=1), xy.max(axis=1)], axis=1)
    rects[~ahead] = (-np.inf, -np.inf, np.inf, np.inf)
    return rects


def caster_parts(obj, entry) -> tuple[list, np.ndarray]:
    """``(names, corners (N, 8, 3))``: the parts of a caster a partial redraw tells apart, with their world boxes:
    a merged bucket's members (``mesh.member_parts``, :func:`~shadow_addon.render.merge.member_parts`: a bucket
    rebuilt because one member moved changes only that member), an instanced caster's instances, else the
    caster itself; ``entry`` names the caster's own parts."""
    parts = obj.mesh.__dict__.get("member_parts")
    if parts is not None and obj.instances is None and np.array_equal(obj.matrix, np.eye(4)):
        return list(parts[0]), parts[1]
    if obj.instances is not None:
        return [entry] * obj.count, instance_boxes(obj)
    m = obj.matrix
    return [entry], (box_corners(*obj.mesh.bounds) @ m[:3, :3].T + m[:3, 3])[None]


def changed_rects(gone: list, came: list, view_proj: np.ndarray) -> np.ndarray:
    """Clip-space rectangles (:func:`_clip_rects`) of the parts of casters ``gone`` and ``came`` (``[(obj, entry),
    ...]``, :func:`caster_parts`) that are not in both, left out where the frustum of ``view_proj`` cannot hold
    them: where a slot's map can differ from the one it holds."""
    sides = []
    for casters in (gone, came):
        names, boxes = [], []
        for obj, entry in casters:
            n, b = caster_parts(obj, entry)
            names += n
            boxes.append(b)
        sides.append((names, np.concatenate(boxes) if boxes else np.zeros((0, 8, 3))))
    (n0, b0), (n1, b1) = sides
    c0, c1 = Counter(n0), Counter(n1)
    keep0 = [c0[n] != c1[n] for n in n0]  # (a part that is on both sides the same number of times is unchanged)
    keep1 = [c0[n] != c1[n] for n in n1]
    boxes = np.concatenate([b0[np.array(keep0, bool)], b1[np.array(keep1, bool)]]).reshape(-1, 8, 3)
    boxes = boxes[~outside(boxes, view_proj)]
    return _clip_rects(boxes, view_proj)


def dirty_rect(rects: list, s, size: int):
    """The pixel rectangle ``(x, y, width, height)`` of slot ``s``'s layer that holds every clip-space rectangle
    of ``rects`` (a texel of margin around them, clamped to the slot's viewport), or None when one of them is
    unbounded.  Drawing the slot's casters into just that rectangle (:func:`draw_slot`'s ``rect``) stores the
    depths a whole redraw would: a texel's depth is the nearest of the triangles that cover it, whatever else
    is drawn."""
    r = np.asarray(rects, np.float64).reshape(-1, 4)
    if not np.isfinite(r).all():
        return None
    vx, vy, vw, vh = s.viewport(size)
    if len(r) == 0:  # nothing that changed can leave depth here
        return (vx, vy, 0, 0)
    x0 = int(np.floor(vx + (r[:, 0].min() + 1.0) * 0.5 * vw)) - 1
    y0 = int(np.floor(vy + (r[:, 1].min() + 1.0) * 0.5 * vh)) - 1
    x1 = int(np.ceil(vx + (r[:, 2].max() + 1.0) * 0.5 * vw)) + 1
    y1 = int(np.ceil(vy + (r[:, 3].max() + 1.0) * 0.5 * vh)) + 1
    x0, y0, x1, y1 = max(x0, vx), max(y0, vy), min(x1, vx + vw), min(y1, vy + vh)
    return (x0, y0, max(x1 - x0, 0), max(y1 - y0, 0))


def crop_matrix(rect, s, size: int) -> np.ndarray:
    """The clip-space matrix that maps pixel rectangle ``rect`` of slot ``s``'s viewport onto the whole clip
    square: ``crop @ view_proj`` culls casters and chunks to what can touch the rectangle (the draws keep
    ``view_proj``: the same rasterisation, only fewer triangles)."""
    vx, vy, vw, vh = s.viewport(size)
    x, y, w, h = rect
    ax0, ax1 = (x - vx) / vw * 2.0 - 1.0, (x + w - vx) / vw * 2.0 - 1.0
    ay0, ay1 = (y - vy) / vh * 2.0 - 1.0, (y + h - vy) / vh * 2.0 - 1.0
    c = np.eye(4)
    c[0, 0], c[0, 3] = 2.0 / (ax1 - ax0), -(ax1 + ax0) / (ax1 - ax0)
    c[1, 1], c[1, 3] = 2.0 / (ay1 - ay0), -(ay1 + ay0) / (ay1 - ay0)
    return c


def _draw_instances(dsh, s, o, batch, resources, cull: np.ndarray) -> None:
    """Every instance of ``o`` that the clip volume of ``cull`` (slot ``s``'s frustum, or the part of it a partial
    redraw draws) can hold, in one draw (counted in ``resources.stats``: ``depth_instances_drawn`` / ``_culled``)."""
    from ..gbuffer import instance_texture

    keep = visible(o, cull)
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


def draw_slot(dsh, s, objs, modes, batches, fb, size, chunks=True, resources=None, rect=None) -> None:
    """Draw slot ``s``'s map into ``fb``: every caster of ``objs`` with its face culling of ``modes``,
    only the triangle chunks the slot's frustum can hold when ``chunks``; a caster with cut-out
    materials (``SceneObject.shadow_cutout``) per material with its opacity cut (``resources``).

    ``rect`` (:func:`dirty_rect`): redraw only that pixel rectangle (cleared and drawn under a scissor, the
    casters and chunks culled to it), the rest of the map kept."""
    vp = s.view_proj
    cull, keep = vp, range(len(objs))
    if rect is not None and rect[2] * rect[3] == 0:
        return
    if rect is not None:
        cull = crop_matrix(rect, s, size) @ vp
        keep = np.flatnonzero(in_frustum(objs, cull))
    with fb.bind():
        if rect is not None:  # after the bind: binding a framebuffer resets the scissor box
            gpu.state.scissor_test_set(True)
            gpu.state.scissor_set(*rect)
        try:
            gpu.state.viewport_set(0, 0, size, size)
            fb.clear(depth=1.0)  # (the scissor box bounds a clear too)
            gpu.state.viewport_set(*s.viewport(size))
            _draw_casters(dsh, s, [objs[k] for k in keep], [modes[k] for k in keep], batches, chunks, resources, cull)
        finally:
            if rect is not None:
                gpu.state.scissor_test_set(False)


def _draw_casters(dsh, s, objs, modes, batches, chunks, resources, cull) -> None:
    """:func:`draw_slot`'s draws: each caster with its culling mode, its chunks culled by ``cull``."""
    vp, axis = s.view_proj, s.axis
    with gpu_util.draw_state(depth_test="LESS", depth_write=True, color_write=False):
        for o, mode in zip(objs, modes):
            m = o.matrix
            flip = np.linalg.det(m[:3, :3]) < 0.0  # a mirroring model matrix turns windings
            gpu.state.face_culling_set(mode)
            gpu.state.front_facing_set(bool(flip))
            a = axis[:3] @ m[:3, :3]
            w = float(axis[:3] @ m[:3, 3] + axis[3])
            if o.instances is not None:  # (group_instances never groups cut-out casters)
                _draw_instances(dsh, s, o, batches[id(o)][0], resources, cull)
                continue
            if resources is not None and o.shadow_cutout:
                _draw_cutout(dsh, s, o, resources, vp @ m, (*a, w))
                continue
            _set_slot(dsh, s, vp @ m, (*a, w))
            batch, bounds, n_tris = batches[id(o)]
            ranges = chunk_ranges(bounds, cull @ m) if chunks else [[0, len(bounds) * CHUNK_TRIANGLES]]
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
