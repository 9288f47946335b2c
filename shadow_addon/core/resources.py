"""GPU resources built from a Scene, cached by content.

Each mesh's vertex buffer is keyed by the mesh's content hash (:attr:`TriMesh.key`), so a
redraw that changed nothing reuses every batch, and an edited mesh rebuilds only its own.
``stats`` counts builds (``<kind>_built``) and evictions (``<kind>_freed``); the viewport
overlay's tests read it to prove idle redraws rebuild nothing.  Techniques keep their own
per-mesh data here too (``cache(...)``), so one place owns every buffer and one ``free()``
releases them.

What stays between frames is a least-recently-used set bounded by bytes
(:data:`DEFAULT_BUDGET_BYTES`, ``Resources(budget_bytes=...)``), not only what the last frame
drew: an animation that cycles through a few meshes, or a sweep that renders mesh after mesh
in one process, reuses each mesh's batches and shadow-volume adjacency instead of rebuilding
them whenever another mesh was drawn in between.  Sizes are what each item holds in GPU buffers
and textures, estimated from the arrays it was built from (:func:`estimate_bytes`).
"""

from __future__ import annotations

from collections import Counter, OrderedDict

import bpy  # noqa: F401  (Blender first: gpu and mathutils exist only once it is loaded)
import gpu
import numpy as np

DEFAULT_BUDGET_BYTES = 512 * 1024 * 1024
"""Bytes of cached resources kept between frames (512 MiB): past it, the least recently used go first."""

_TEXEL_BYTES = {"RGBA32F": 16, "RGBA16F": 8, "RG32F": 8, "RGBA8": 4, "R32F": 4, "DEPTH_COMPONENT32F": 4}
_TEXEL_BYTES |= {"DEPTH_COMPONENT24": 4, "RG16F": 4, "R16F": 2, "R8": 1, "DEPTH24_STENCIL8": 4}


def estimate_bytes(item, _depth: int = 0) -> int:
    """Bytes a cached item holds, as far as can be seen from Python: a texture's texels, numpy arrays
    (the data a batch was uploaded from: the GPU copy has the same size), and what lists, tuples,
    dicts and plain objects hold of those (three levels deep).  A bare ``GPUBatch`` shows nothing
    (its buffers are not exposed): :meth:`Resources.cache` takes ``nbytes`` for those."""
    if item is None or _depth > 3:
        return 0
    if isinstance(item, np.ndarray):
        return int(item.nbytes)
    if isinstance(item, gpu.types.GPUTexture):
        layers = max(int(getattr(item, "depth", 0) or 0), 1)
        return int(item.width) * int(item.height) * layers * _TEXEL_BYTES.get(item.format, 4)
    if isinstance(item, (list, tuple)):
        return sum(estimate_bytes(v, _depth + 1) for v in item)
    if isinstance(item, dict):
        return sum(estimate_bytes(v, _depth + 1) for v in item.values())
    if hasattr(item, "__dict__") and not isinstance(item, type):
        return sum(estimate_bytes(v, _depth + 1) for v in vars(item).values())
    return 0


class Resources:
    def __init__(self, budget_bytes: int = DEFAULT_BUDGET_BYTES):
        self._items: OrderedDict[tuple, object] = OrderedDict()  # least recently used first
        self._sizes: dict[tuple, int] = {}
        self._used: set[tuple] = set()
        self.budget_bytes = int(budget_bytes)
        self.stats: Counter = Counter()

    @property
    def bytes(self) -> int:
        """Bytes held now (the sum of each item's estimate)."""
        return sum(self._sizes.values())

    def cache(self, kind: str, key: str, build, nbytes: int | None = None):
        """Return the resource ``(kind, key)``, building it with ``build()`` the first time; ``nbytes``:
        what it holds on the GPU, where :func:`estimate_bytes` cannot see it."""
        k = (kind, key)
        item = self._items.get(k)
        if item is None:
            item = build()
            self._items[k] = item
            self._sizes[k] = int(nbytes) if nbytes is not None else estimate_bytes(item)
            self.stats[f"{kind}_built"] += 1
        else:
            self._items.move_to_end(k)
        self._used.add(k)
        return item

    def gbuffer_batches(self, shader, mesh) -> list[tuple[int, gpu.types.GPUBatch]]:
        """Non-indexed triangle lists with per-corner shading normals, UVs and vertex colours, one per material.

        ``[(material index, batch), ...]`` in the order of :attr:`TriMesh.material_groups`;
        each batch is cached (kind ``gbuffer_batch``) under the mesh's content key."""
        out = []
        for index, tris in mesh.material_groups:

            def build(index=index, tris=tris):
                from gpu_extras.batch import batch_for_shader

                tris = self.triangle_order(mesh, index, tris)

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

            nbytes = len(tris) * 3 * (3 + 3 + 2 + 3) * 4  # float32 pos, nor, uv, vcol per corner
            out.append((index, self.cache("gbuffer_batch", f"{mesh.key}/{index}", build, nbytes)))
        return out

    def triangle_order(self, mesh, index: int, tris: np.ndarray) -> np.ndarray:
        """The triangles ``tris`` of material group ``index`` in the order :meth:`gbuffer_batches` holds them: as
        they are, or for a group of :data:`~shadow_addon.core.spatial.CONE_MIN_TRIANGLES` or more in Morton order
        of their centroids (kind ``gbuffer_order``), so that the G-buffer can leave out chunks of them that face
        away (:func:`~shadow_addon.core.spatial.back_facing`)."""
        from .spatial import CONE_MIN_TRIANGLES, morton_order

        if len(tris) < CONE_MIN_TRIANGLES:
            return tris
        return self.cache(
            "gbuffer_order",
            f"{mesh.key}/{index}",
            lambda: tris[morton_order(mesh.positions[mesh.triangles[tris]].mean(axis=1))],
        )

    def cutout_batches(self, shader, mesh) -> list[tuple[int, gpu.types.GPUBatch]]:
        """Positions and UVs per corner, one batch per material: the shadow maps' cut-out depth pass
        (``[(material index, batch), ...]`` as :meth:`gbuffer_batches`, kind ``cutout_batch``)."""
        out = []
        for index, tris in mesh.material_groups:

            def build(tris=tris):
                from gpu_extras.batch import batch_for_shader

                corners = mesh.positions[mesh.triangles[tris]].reshape(-1, 3).astype(np.float32)
                if mesh.uvs is not None:
                    uvs = mesh.uvs[tris].reshape(-1, 2).astype(np.float32)
                else:
                    uvs = np.zeros((len(corners), 2), np.float32)
                return batch_for_shader(shader, "TRIS", {"pos": corners, "uv": uvs})

            nbytes = len(tris) * 3 * (3 + 2) * 4
            out.append((index, self.cache("cutout_batch", f"{mesh.key}/{index}", build, nbytes)))
        return out

    def image_texture(self, image) -> gpu.types.GPUTexture:
        """A material image (:class:`~shadow_addon.core.scene.Image`) on the GPU, cached by its pixels."""

        def build():
            h, w = image.pixels.shape[:2]
            flat = np.ascontiguousarray(image.pixels, dtype=np.float32).ravel()
            return gpu.types.GPUTexture((w, h), format="RGBA16F", data=gpu.types.Buffer("FLOAT", flat.size, flat))

        h, w = image.pixels.shape[:2]
        return self.cache("image", image.key, build, w * h * 8)

    def begin_frame(self):
        self._used = set()

    def prune(self):
        """Keep what fits the budget, dropping the least recently used first.

        What this frame used is never dropped (the frame's working set may exceed the budget:
        it would be rebuilt at once).  Resources of a mesh this frame drew count as used now
        even when this frame's techniques did not touch them (keys are ``mesh.key`` or
        ``mesh.key/<part>``): the G-buffer draws every mesh of the scene, so a technique's
        per-mesh data (adjacency, caster batches) outlives frames of other techniques on the same
        scene; rebuilding it each time the technique changes cost more than the technique's own
        passes (shadow volumes' adjacency on a 1M-triangle mesh takes seconds).  Meshes not drawn
        (objects deleted or edited, the other meshes of an animation) keep theirs until the
        budget needs the room."""
        live = {k[1].split("/", 1)[0] for k in self._used}
        for k in list(self._items):
            if k not in self._used and k[1].split("/", 1)[0] in live:
                self._items.move_to_end(k)
        total = self.bytes
        for k in list(self._items):
            if total <= self.budget_bytes:
                break
            if k in self._used or k[1].split("/", 1)[0] in live:
                continue
            del self._items[k]
            total -= self._sizes.pop(k)
            self.stats[f"{k[0]}_freed"] += 1

    def free(self):
        self._items.clear()
        self._sizes.clear()
        self._used.clear()

    def __len__(self):
        return len(self._items)
