"""GPU resources built from a Scene, cached by content.

Each mesh's vertex buffer is keyed by the mesh's content hash (:attr:`TriMesh.key`), so a
redraw that changed nothing reuses every batch, and an edited mesh rebuilds only its own.
``stats`` counts builds; the viewport overlay's tests read it to prove idle redraws
rebuild nothing.  Techniques keep their own per-mesh data here too (``cache(...)``), so
one place owns every buffer and one ``free()`` releases them.
"""

from __future__ import annotations

from collections import Counter

import bpy  # noqa: F401  (Blender first: gpu and mathutils exist only once it is loaded)
import gpu
import numpy as np


class Resources:
    def __init__(self):
        self._items: dict[tuple, object] = {}
        self._used: set[tuple] = set()
        self.stats: Counter = Counter()

    def cache(self, kind: str, key: str, build):
        """Return the resource ``(kind, key)``, building it with ``build()`` the first time."""
        k = (kind, key)
        item = self._items.get(k)
        if item is None:
            item = build()
            self._items[k] = item
            self.stats[f"{kind}_built"] += 1
        self._used.add(k)
        return item

    def gbuffer_batches(self, shader, mesh) -> list[tuple[int, gpu.types.GPUBatch]]:
        """Non-indexed triangle lists with per-corner shading normals, UVs and vertex colours, one per material.

        ``[(material index, batch), ...]`` in the order of :attr:`TriMesh.material_groups`;
        each batch is cached (kind ``gbuffer_batch``) under the mesh's content key."""
        out = []
        for index, tris in mesh.material_groups:

            def build(tris=tris):
                from gpu_extras.batch import batch_for_shader

                corners = mesh.positions[mesh.triangles[tris]].reshape(-1, 3).astype(np.float32)
                normals = mesh.corner_normals[tris].reshape(-1, 3).astype(np.float32)
                if mesh.uvs is not None:
                    uvs = mesh.uvs[tris].reshape(-1, 2).astype(np.float32)
                else:
                    uvs = np.zeros((len(corners), 2), np.float32)
                if mesh.corner_colors is not None:
                    vcol = mesh.corner_colors[tris].reshape(-1, 3).astype(np.float32)
                elif mesh.colors is not None:
                    vcol = mesh.colors[mesh.triangles[tris]].reshape(-1, 3).astype(np.float32)
                else:
                    vcol = np.ones((len(corners), 3), np.float32)
                attrs = {"pos": corners, "nor": normals, "uv": uvs, "vcol": vcol}
                return batch_for_shader(shader, "TRIS", attrs)

            out.append((index, self.cache("gbuffer_batch", f"{mesh.key}/{index}", build)))
        return out

    def image_texture(self, image) -> gpu.types.GPUTexture:
        """A material image (:class:`~shadow_addon.core.scene.Image`) on the GPU, cached by its pixels."""

        def build():
            h, w = image.pixels.shape[:2]
            flat = np.ascontiguousarray(image.pixels, dtype=np.float32).ravel()
            return gpu.types.GPUTexture((w, h), format="RGBA16F", data=gpu.types.Buffer("FLOAT", flat.size, flat))

        return self.cache("image", image.key, build)

    def begin_frame(self):
        self._used = set()

    def prune(self):
        """Drop the resources of meshes this frame did not draw (objects deleted or edited).

        A resource is kept when this frame used it, or when this frame used anything of the
        same mesh (keys are ``mesh.key`` or ``mesh.key/<part>``): the G-buffer draws every
        mesh of the scene, so a technique's per-mesh data (adjacency, caster batches)
        survives frames of other techniques on the same scene; rebuilding it each time
        the technique changes cost more than the technique's own passes (shadow volumes'
        adjacency on a 1M-triangle mesh takes seconds)."""
        live = {k[1].split("/", 1)[0] for k in self._used}
        for k in list(self._items):
            if k not in self._used and k[1].split("/", 1)[0] not in live:
                del self._items[k]
                self.stats[f"{k[0]}_freed"] += 1

    def free(self):
        self._items.clear()
        self._used.clear()

    def __len__(self):
        return len(self._items)
