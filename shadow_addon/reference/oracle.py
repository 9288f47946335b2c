"""Ground truth computed without the GPU passes: exact ray-cast shadows and ray-traced AO.

Every technique's fidelity test and ``scripts/compare.py`` hold GPU results against this.
Rays are cast with ``mathutils.bvhtree.BVHTree`` over every object of the scene in world
space (the floor included).  ``BVHTree.ray_cast`` takes one ray per call, so the per-pixel
loop is a tight comprehension over precomputed numpy rows: about 1-2 microseconds of
Python per ray on top of the cast itself (see ``timings`` in the returned dicts).

Conventions match the renderer's passes: arrays are (H, W) with row 0 at the top, positions
are world space with NaN where nothing was hit, visibility is 1 = lit, 0 = shadowed.
"""

from __future__ import annotations

import time

import bpy  # noqa: F401  (Blender first: gpu and mathutils exist only once it is loaded)
import numpy as np
from mathutils import Vector
from mathutils.bvhtree import BVHTree

from ..core import lightshape
from ..core.scene import light_mask

RAY_OFFSET = 1e-4
"""Ray origins start this far (in bounding-sphere radii) off the surface, along the normal.

Larger than float32 G-buffer positions' error (~1e-6 at scene scale) so a surface never
shadows itself through rounding, small enough not to jump over any real occluder."""


class Oracle:
    """A BVH of one scene, reused for every light and query."""

    def __init__(self, scene):
        start = time.perf_counter()
        verts, tris, offset = [], [], 0
        for obj in scene.objects:  # an instanced object: every instance's copy of the mesh
            n_verts = len(obj.mesh.positions)
            verts.append(obj.world_positions())
            copies = offset + n_verts * np.arange(obj.count)[:, None, None]
            tris.append((obj.mesh.triangles[None] + copies).reshape(-1, 3))
            offset += n_verts * obj.count
        v = np.concatenate(verts)
        t = np.concatenate(tris)
        self.scene = scene
        self.tree = BVHTree.FromPolygons(v.tolist(), t.tolist(), all_triangles=True, epsilon=0.0)
        self.eps = RAY_OFFSET * scene.radius
        self.build_seconds = time.perf_counter() - start

    # -- primary visibility ---------------------------------------------------------------------
    def primary_hits(self, view) -> np.ndarray:
        """World position of the first surface through each pixel centre, (H, W, 3), NaN on a miss."""
        origins, dirs = view.pixel_rays()
        out = np.full(origins.shape, np.nan)
        cast = self.tree.ray_cast
        flat_o, flat_d = origins.reshape(-1, 3), dirs.reshape(-1, 3)
        hits = [cast(Vector(o), Vector(d))[0] for o, d in zip(flat_o.tolist(), flat_d.tolist())]
        flat = out.reshape(-1, 3)
        for i, h in enumerate(hits):
            if h is not None:
                flat[i] = h
        return out

    # -- hard shadows -----------------------------------------------------------------------------
    def shadow_visibility(self, position: np.ndarray, normal: np.ndarray, light, mask=None) -> np.ndarray:
        """Exact hard-shadow visibility of each pixel's surface point for a point-like light.

        Returns (H, W) float32: 1 lit, 0 shadowed, NaN outside ``mask`` (default: the
        pixels the light can light at all, :func:`light_mask`).
        """
        if mask is None:
            mask = light_mask(light, position, normal, min_ndotl=0.0)
        out = np.full(mask.shape, np.nan, dtype=np.float32)
        if not light.cast_shadow:  # a light with shadows off lights everything it reaches
            out[mask] = 1.0
            return out
        p = position[mask].astype(np.float64)
        n = normal[mask].astype(np.float64)
        if light.type == "sun":
            d = np.broadcast_to(-light.direction, p.shape)
            dist = np.full(len(p), 1e30)
        else:
            d = light.position - p
            dist = np.linalg.norm(d, axis=1)
            d = d / np.maximum(dist, 1e-12)[:, None]
        # offset towards the side of the surface the light is on
        side = np.sign(np.einsum("ij,ij->i", n, d))[:, None]
        side[side == 0] = 1.0
        origin = p + n * side * self.eps
        limit = np.maximum(dist - self.eps, 0.0)
        cast = self.tree.ray_cast
        lit = np.fromiter(
            (
                cast(Vector(o), Vector(r), max_d)[0] is None
                for o, r, max_d in zip(origin.tolist(), d.tolist(), limit.tolist())
            ),
            dtype=bool,
            count=len(p),
        )
        out[mask] = lit.astype(np.float32)
        return out

    # -- soft shadows -------------------------------------------------------------------------------
    def soft_visibility(
        self, position: np.ndarray, normal: np.ndarray, light, rays: int = 64, pixels=None, mask=None, seed: int = 0
    ) -> np.ndarray:
        """Fractional visibility of a light with a size: the share of the light it receives that arrives,
        over ``rays`` rays to its shape, each weighed by its point's geometric term (see below).

        Rays go to points of the light's shape (:mod:`shadow_addon.core.lightshape`: a point or
        spot light's sphere seen as a disk, a sun's cone, an area light's rectangle, disk or
        ellipse), stratified by the R2 sequence and rotated per pixel by a hash of (seed,
        pixel), so a pixel gets the same answer in any subset.  ``pixels`` (N, 2) rows/cols
        limits the work; others are NaN, as is everything outside ``mask`` (default: what the
        light can light, :func:`light_mask`).  A light without a size gives the hard answer.
        """
        if mask is None:
            mask = light_mask(light, position, normal, min_ndotl=0.0)
        if not lightshape.has_size(light) or not light.cast_shadow:
            return self.shadow_visibility(position, normal, light, mask=mask)
        h, w = mask.shape
        rows, cols = _subset(mask, pixels)
        p = position[rows, cols].astype(np.float64)
        n = normal[rows, cols].astype(np.float64)
        pixel_id = rows.astype(np.uint64) * np.uint64(w) + cols.astype(np.uint64)
        base = pixel_id * np.uint64(2) + np.uint64(seed) * np.uint64(0x9E3779B1) + np.uint64(0x5EED)
        shift = np.stack([_uniform(base), _uniform(base + np.uint64(1))], axis=-1)  # (N, 2)
        u = np.mod(lightshape.r2_points(rays)[None, :, :] + shift[:, None, :], 1.0)  # (N, rays, 2)
        receivers = np.repeat(p[:, None, :], rays, axis=1)
        pts = lightshape.shape_points(light, u, receivers)
        if light.type == "sun":
            d = pts
            dist = np.full(d.shape[:2], 1e30)
        else:
            d = pts - receivers
            dist = np.linalg.norm(d, axis=-1)
            d = d / np.maximum(dist, 1e-12)[..., None]
        facing = np.einsum("nc,nrc->nr", n, d)  # a ray below the surface's tangent plane arrives nowhere
        side = np.sign(facing)
        side[side == 0] = 1.0
        origin = receivers + n[:, None, :] * side[..., None] * self.eps
        limit = np.maximum(dist - self.eps, 0.0)
        cast = self.tree.ray_cast
        flat_o, flat_d, flat_l = origin.reshape(-1, 3).tolist(), d.reshape(-1, 3).tolist(), limit.reshape(-1).tolist()
        arrived = np.fromiter(
            (cast(Vector(o), Vector(r), m)[0] is None for o, r, m in zip(flat_o, flat_d, flat_l)),
            dtype=bool,
            count=len(flat_o),
        ).reshape(len(p), rays)
        front = np.sign(np.einsum("nc,nc->n", n, np.mean(d, axis=1)))[:, None]  # the side the light is on
        arrived &= facing * front > 0.0
        # each ray weighs by its point's share of the light the surface receives (as in Cycles): cos_r,
        # over d^2 for a point, spot or area light, times cos_e at an area light's emitter
        weight = np.abs(facing)
        if light.type != "sun":
            weight = weight / np.maximum(dist, 1e-12) ** 2
        if light.type == "area":
            weight = weight * np.maximum(-np.einsum("nrc,c->nr", d, np.asarray(light.direction, np.float64)), 0.0)
        total = weight.sum(axis=1)
        share = np.where(total > 0, (arrived * weight).sum(axis=1) / np.where(total > 0, total, 1.0), arrived.mean(1))
        out = np.full((h, w), np.nan, dtype=np.float32)
        out[rows, cols] = share
        return out

    # -- ambient occlusion ---------------------------------------------------------------------------
    def ambient_occlusion(
        self, position: np.ndarray, normal: np.ndarray, radius: float, rays: int = 64, pixels=None, seed: int = 0
    ) -> np.ndarray:
        """Ray-traced AO: the share of ``rays`` cosine-weighted rays that travel ``radius`` unblocked.

        ``pixels`` is an optional (N, 2) array of (row, col) to evaluate (a subset where the
        full image would be slow); other pixels are NaN.  Returns (H, W) float32, 1 = open.
        """
        h, w = position.shape[:2]
        rows, cols = _subset(np.all(np.isfinite(position), axis=-1), pixels)
        p = position[rows, cols].astype(np.float64)
        n = normal[rows, cols].astype(np.float64)
        # cosine-weighted directions in a local frame: z = sqrt(1 - u), r = sqrt(u); the random
        # numbers are a hash of (seed, pixel, ray), so a pixel gets the same rays in any subset
        pixel_id = (rows.astype(np.uint64) * np.uint64(w) + cols.astype(np.uint64))[:, None]
        ray_id = np.arange(rays, dtype=np.uint64)[None, :]
        base = (pixel_id * np.uint64(rays) + ray_id) * np.uint64(2) + np.uint64(seed) * np.uint64(0x9E3779B1)
        u1 = _uniform(base)
        u2 = _uniform(base + np.uint64(1))
        r = np.sqrt(u1)
        phi = 2.0 * np.pi * u2
        local = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(1.0 - u1, 0.0))], axis=-1)
        t, b = lightshape.frame(n)
        dirs = local[..., 0:1] * t[:, None] + local[..., 1:2] * b[:, None] + local[..., 2:3] * n[:, None]
        origin = p + n * self.eps
        cast = self.tree.ray_cast
        o_rep = np.repeat(origin, rays, axis=0).tolist()
        open_ = np.fromiter(
            (cast(Vector(o), Vector(d), radius)[0] is None for o, d in zip(o_rep, dirs.reshape(-1, 3).tolist())),
            dtype=bool,
            count=len(o_rep),
        ).reshape(len(p), rays)
        out = np.full((h, w), np.nan, dtype=np.float32)
        out[rows, cols] = open_.mean(axis=1)
        return out


def _subset(valid: np.ndarray, pixels) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of the ``valid`` pixels, or of those among ``pixels`` ((N, 2) rows/cols) that are valid."""
    if pixels is None:
        return np.nonzero(valid)
    pixels = np.asarray(pixels)
    keep = valid[pixels[:, 0], pixels[:, 1]]
    return pixels[keep, 0], pixels[keep, 1]


def _uniform(x: np.ndarray) -> np.ndarray:
    """Uniform [0, 1) floats from uint64 counters (splitmix64 finaliser): reproducible per element."""
    with np.errstate(over="ignore"):
        z = x + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) / float(1 << 53)
