"""The shadow-map technique's GPU resources (GPU side): the depth and visibility arrays, their
framebuffers, the one-pass draws' targets, the uniform buffers, the hole check's target and the
caster batches.

The arrays live on the technique instance (rebuilt only when size or layer count change), the
caster batches in the renderer's :class:`~shadow_addon.core.resources.Resources` keyed by mesh
content.  :class:`Targets` is a mixin of :class:`~.technique.ShadowMap`, which sets the fields in
its ``__init__``.
"""

from __future__ import annotations

import bpy  # noqa: F401  (Blender first: gpu exists only once it is loaded)
import gpu
import numpy as np

from ...core import compat, gpu_util
from .chunks import morton_chunks
from .shaders import PASS_LIGHTS

VISIBILITY_ARRAYS_KEPT = 4
"""Visibility arrays kept for different frame sizes (viewports of several sizes redraw in turn)."""


class Targets:
    """GPU resources of :class:`~.technique.ShadowMap` (a mixin: it owns the fields)."""

    def _depth_array(self, size: int, layers: int):
        if self._depth is None or self._depth[0] != size or self._depth[1] != layers:
            tex = gpu_util.new_texture((size, size), "shadow maps", layers=layers, format="DEPTH_COMPONENT32F")
            fbs = [gpu.types.GPUFrameBuffer(depth_slot=compat.layer_attachment(tex, i)) for i in range(layers)]
            self._depth = (size, layers, tex, fbs)
            self._drawn, self._cap_target = {}, None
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

    def _cap_framebuffer(self, size: int, layer: int):
        """The hole check's framebuffer of one layer: the layer's depth and an R8 colour target."""
        if self._cap_target is None or self._cap_target[0] != size:
            tex = gpu_util.new_texture((size, size), "shadow-map hole check", format="R8")
            self._cap_target = (size, tex, {})
        _, tex, fbs = self._cap_target
        fb = fbs.get(layer)
        if fb is None:
            fb = fbs[layer] = gpu.types.GPUFrameBuffer(
                depth_slot=compat.layer_attachment(self._depth[2], layer), color_slots=(tex,)
            )
        return fb

    def _caster_batch(self, sh, mesh):
        """``(batch, chunk bounds (C, 2, 3), triangles)``: the mesh's triangles in spatial chunks
        (:func:`.chunks.morton_chunks`), so a slot draws only the chunks its frustum can hold."""

        def build():
            from gpu_extras.batch import batch_for_shader

            tris, bounds = morton_chunks(mesh)
            batch = batch_for_shader(
                sh, "TRIS", {"pos": mesh.positions.astype(np.float32)}, indices=tris.astype(np.int32)
            )
            return batch, bounds, len(tris)

        return self.renderer.resources.cache("shadow_map_caster", mesh.key, build)

    def free(self) -> None:
        self._depth = self._cap_target = None
        self._slot_ubo.free()
        self._slot_frame_ubo.free()
        self._vis.clear()
        self._fused.clear()
        self._drawn = {}
