"""The one triangle-mesh form every pass reads, and the ways to build it.

A :class:`TriMesh` holds *welded* positions (vertices that OBJ files split at UV or
normal seams are merged by position, so adjacency and the manifold report see the
real surface), int32 triangles, and derived data (face normals, corner normals for
shading, the manifold report) computed once on demand.  Positions are in the
mesh's own raw coordinates; the object that places the mesh in the world carries
the 4x4 matrix.

Sources:
- OBJ files, parsed by the project's own numpy reader (:mod:`.obj_reader`: no trimesh,
  which a stock Blender does not have; n-gons fan-triangulated), then welded here.
- Blender meshes, read by :mod:`shadow_addon.bridge.sync` (``mesh_from_blender``) from the
  evaluated depsgraph with ``foreach_get``.
"""

from __future__ import annotations

import hashlib
import os
import stat
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

WELD_RELATIVE = 1e-9
"""Positions equal after rounding to this fraction of the mesh's largest bounding-box side are one vertex.

Relative, so a mesh welds the same at any scale: a fixed absolute 1e-9 merged every vertex of a
mesh modelled in metres and scaled to 1e-12, and collapsed thousands of the bunny's triangles at
1e-6, while doing nothing for a mesh in micrometres at 1e6.  For the shipped meshes (a few units
across) it merges exactly the vertices 1e-9 did: their seams repeat positions bit for bit."""

SMOOTH_ANGLE_DEG = 30.0
"""Corners whose face normal is further than this from the smooth vertex normal shade flat.

Keeps CAD edges (fandisk) and platonic solids (the dodecahedron) crisp while scans
(bunny) shade smooth; it only affects shading normals, never visibility."""

# Blender's OBJ importer default: forward -Z, up Y  ->  (x, y, z)_obj = (x, -z, y)_blender
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


class MeshError(ValueError):
    """A mesh file or object cannot be used; ``str()`` is one line naming the file and problem."""


@dataclass(frozen=True)
class ManifoldReport:
    """Edge statistics of a welded mesh: what the shadow-volume pass needs to know."""

    vertices: int
    triangles: int
    edges: int
    open_edges: int
    nonmanifold_edges: int
    degenerate_triangles: int

    @property
    def closed(self) -> bool:
        """Every edge has exactly two faces (a closed 2-manifold surface)."""
        return self.open_edges == 0 and self.nonmanifold_edges == 0

    def as_dict(self) -> dict:
        return {
            "vertices": self.vertices,
            "triangles": self.triangles,
            "edges": self.edges,
            "open_edges": self.open_edges,
            "nonmanifold_edges": self.nonmanifold_edges,
            "degenerate_triangles": self.degenerate_triangles,
            "closed": self.closed,
        }

    def summary(self) -> str:
        kind = "closed" if self.closed else "open"
        return (
            f"{kind}: {self.triangles} triangles, {self.open_edges} open edges, "
            f"{self.nonmanifold_edges} non-manifold edges, {self.degenerate_triangles} degenerate triangles"
        )


@dataclass(eq=False)
class TriMesh:
    """Welded triangle mesh in raw (file or object-local) coordinates.

    Optional per-corner and per-triangle data, as the source gives it (None: not given):
    ``normals`` (T, 3, 3) shading normals (Blender's corner normals, an OBJ's ``vn``) that
    replace the crease rule of :attr:`corner_normals`; ``uvs`` (T, 3, 2) texture
    coordinates; ``material_index`` (T,) index into the placing object's materials.
    """

    positions: np.ndarray  # (V, 3) float64
    triangles: np.ndarray  # (T, 3) int32
    name: str = "mesh"
    source: dict = field(default_factory=dict)
    normals: np.ndarray | None = None  # (T, 3, 3) float32 shading normals per corner
    uvs: np.ndarray | None = None  # (T, 3, 2) float32
    material_index: np.ndarray | None = None  # (T,) int32
    colors: np.ndarray | None = None  # (V, 3) per-vertex colours from the file (``v x y z r g b``), if all have one
    corner_colors: np.ndarray | None = None  # (T, 3, 3) linear colour attribute per corner (Blender meshes)
    warnings: list = field(default_factory=list)  # what the loader skipped, one line each

    def __post_init__(self):
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float64).reshape(-1, 3)
        self.triangles = np.ascontiguousarray(self.triangles, dtype=np.int32).reshape(-1, 3)
        t = len(self.triangles)
        if self.normals is not None:
            self.normals = np.ascontiguousarray(self.normals, dtype=np.float32).reshape(t, 3, 3)
        if self.uvs is not None:
            self.uvs = np.ascontiguousarray(self.uvs, dtype=np.float32).reshape(t, 3, 2)
        if self.material_index is not None:
            self.material_index = np.ascontiguousarray(self.material_index, dtype=np.int32).reshape(t)
        if self.corner_colors is not None:
            self.corner_colors = np.ascontiguousarray(self.corner_colors, dtype=np.float32).reshape(t, 3, 3)

    # -- identity -------------------------------------------------------------------------
    @cached_property
    def key(self) -> str:
        """Content hash: GPU resources built from this mesh are cached under it."""
        h = hashlib.blake2b(digest_size=16)
        h.update(self.positions.tobytes())
        h.update(self.triangles.tobytes())
        for extra in (self.normals, self.uvs, self.material_index, self.colors):
            h.update(b"-" if extra is None else extra.tobytes())
        if self.corner_colors is not None:  # (hashed only when present: keys of other meshes stay as they were)
            h.update(b"corner_colors" + self.corner_colors.tobytes())
        return h.hexdigest()

    @cached_property
    def material_groups(self) -> list[tuple[int, np.ndarray]]:
        """``[(material index, triangle indices), ...]``: one draw per material (index 0 without materials)."""
        if self.material_index is None or len(self.triangles) == 0:
            return [(0, np.arange(len(self.triangles)))]
        order = np.argsort(self.material_index, kind="stable")
        values, starts = np.unique(self.material_index[order], return_index=True)
        bounds = list(starts[1:]) + [len(order)]
        return [(int(v), order[a:b]) for v, a, b in zip(values, starts, bounds)]

    # -- geometry ---------------------------------------------------------------------------
    @cached_property
    def face_normals_raw(self) -> np.ndarray:
        """Unnormalised face normals (length = twice the area), (T, 3)."""
        p = self.positions[self.triangles]
        return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])

    @cached_property
    def face_normals(self) -> np.ndarray:
        n = self.face_normals_raw
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return np.divide(n, length, out=np.zeros_like(n), where=length > 0)

    @cached_property
    def vertex_normals(self) -> np.ndarray:
        """Area-weighted vertex normals on the welded mesh, (V, 3), unit (zero for isolated vertices)."""
        acc = np.zeros_like(self.positions)
        n = self.face_normals_raw
        for k in range(3):
            np.add.at(acc, self.triangles[:, k], n)
        length = np.linalg.norm(acc, axis=1, keepdims=True)
        return np.divide(acc, length, out=np.zeros_like(acc), where=length > 0)

    @cached_property
    def corner_normals(self) -> np.ndarray:
        """Shading normal per triangle corner, (T, 3, 3): the source's own (:attr:`normals`) when it
        gave them, else smooth unless the surface creases.

        A vertex is a crease vertex when any face around it leans more than
        ``SMOOTH_ANGLE_DEG`` from its vertex normal; corners there take their face's
        normal.  Testing the worst face (not each corner's own face) matters for n-gons
        fanned into triangles: the fan skews the area-weighted vertex normal towards one
        face, which would leave some corners of a flat face smooth.
        """
        if self.normals is not None:
            return self.normals.astype(np.float64)
        tri = self.triangles
        smooth = self.vertex_normals[tri]
        flat = np.repeat(self.face_normals[:, None, :], 3, axis=1)
        cos_face = np.einsum("tkc,tkc->tk", smooth, flat)
        worst = np.full(len(self.positions), 1.0)
        np.minimum.at(worst, tri.reshape(-1), cos_face.reshape(-1))
        use_smooth = worst[tri] >= np.cos(np.radians(SMOOTH_ANGLE_DEG))
        return np.where(use_smooth[..., None], smooth, flat)

    @cached_property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        used = self.positions[np.unique(self.triangles)] if len(self.triangles) else self.positions
        return used.min(axis=0), used.max(axis=0)

    # -- topology ---------------------------------------------------------------------------
    @cached_property
    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unique undirected edges.

        Returns ``(edges (E,2) sorted vertex pairs, edge_of_corner (T*3,), face_count (E,))``
        where corner ``3*t+k`` is the edge from vertex k to vertex k+1 of triangle t.
        """
        t = self.triangles.astype(np.int64)
        a, b = t.reshape(-1), np.roll(t, -1, axis=1).reshape(-1)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        n = max(int(len(self.positions)), 1)
        # one int64 key per edge: 1-D unique is several times faster than unique(axis=0)
        keys, inverse, counts = np.unique(lo * n + hi, return_inverse=True, return_counts=True)
        edges = np.stack([keys // n, keys % n], axis=1).astype(np.int32)
        return edges, inverse.reshape(-1).astype(np.int32), counts

    def edge_face_count(self, pairs: np.ndarray) -> np.ndarray:
        """Faces on each of the edges ``pairs`` (K, 2) of welded vertex indices; 0 for a non-edge."""
        edges, _, counts = self.edges
        n = max(int(len(self.positions)), 1)
        keys = edges[:, 0].astype(np.int64) * n + edges[:, 1]  # sorted: they come from np.unique
        p = np.sort(np.asarray(pairs, np.int64).reshape(-1, 2), axis=1)
        wanted = p[:, 0] * n + p[:, 1]
        if len(keys) == 0:
            return np.zeros(len(wanted), np.int64)
        pos = np.clip(np.searchsorted(keys, wanted), 0, len(keys) - 1)
        return np.where(keys[pos] == wanted, counts[pos], 0)

    @cached_property
    def degenerate_mask(self) -> np.ndarray:
        """Triangles with a repeated vertex or (near) zero area relative to the mesh size."""
        t = self.triangles
        repeated = (t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 2] == t[:, 0])
        lo, hi = self.bounds
        scale2 = float(np.dot(hi - lo, hi - lo)) or 1.0
        tiny = np.linalg.norm(self.face_normals_raw, axis=1) <= 1e-12 * scale2
        return repeated | tiny

    @cached_property
    def report(self) -> ManifoldReport:
        edges, _, counts = self.edges
        return ManifoldReport(
            vertices=int(len(np.unique(self.triangles))) if len(self.triangles) else 0,
            triangles=int(len(self.triangles)),
            edges=int(len(edges)),
            open_edges=int(np.count_nonzero(counts == 1)),
            nonmanifold_edges=int(np.count_nonzero(counts > 2)),
            degenerate_triangles=int(np.count_nonzero(self.degenerate_mask)),
        )


# -- construction -----------------------------------------------------------------------------


def weld_tolerance(positions: np.ndarray) -> float | None:
    """The welding grid of these positions: :data:`WELD_RELATIVE` times the largest bounding-box side of the
    finite ones; None (only equal positions weld) for an empty set, one point, or no finite extent."""
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    finite = p[np.all(np.isfinite(p), axis=1)]
    if len(finite) < 2:
        return None
    extent = float((finite.max(axis=0) - finite.min(axis=0)).max())
    tol = WELD_RELATIVE * extent
    return tol if np.isfinite(tol) and tol > 0 else None


def weld_index(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which vertices are one after welding: ``(first, remap)``.

    Welded vertex i is ``positions[first[i]]``; input vertex v becomes welded vertex
    ``remap[v]``.  Positions equal after rounding to :func:`weld_tolerance` (relative to the
    mesh's size) weld; the file's order is kept.
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    tol = weld_tolerance(positions)
    if tol is None:
        keys = positions + 0.0  # + 0.0 folds -0.0 into 0.0
    else:  # grid cells counted from the box's corner: numbers up to 1 / WELD_RELATIVE, exact in float64
        with np.errstate(invalid="ignore", over="ignore"):
            lo = np.nanmin(np.where(np.isfinite(positions), positions, np.nan), axis=0)
            keys = np.round((positions - lo) / tol) + 0.0
    keys = np.ascontiguousarray(keys)
    # view each row's 24 bytes as one opaque item: 1-D unique, much faster than unique(axis=0)
    rows = keys.view(np.dtype((np.void, keys.dtype.itemsize * 3))).reshape(-1)
    _, first, inverse = np.unique(rows, return_index=True, return_inverse=True)
    order = np.argsort(first)  # keep the file's vertex order (stable, readable debugging)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return first[order], rank[inverse.reshape(-1)].astype(np.int32)


def weld(positions: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices with equal positions (at :func:`weld_tolerance`); return ``(positions, triangles)``."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    first, remap = weld_index(positions)
    return positions[first], remap[np.asarray(triangles)].astype(np.int32)


READER_VERSION = 1
"""Version of what :func:`load_obj` makes of a file's bytes (parsing and welding): raise it when the same file
would give other positions or triangles, so a sidecar written before says its mesh may differ."""

MAX_OBJ_BYTES = 2_000_000_000
"""OBJ files larger than this (bytes) are refused before they are read; ``load_obj(max_bytes=...)`` overrides."""


def _kind_of(mode: int) -> str:
    for test, kind in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device")):
        if test(mode):
            return kind
    return "a block device" if stat.S_ISBLK(mode) else "not a regular file"


def _size_text(n: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{int(n)} bytes"


def read_obj_bytes(path: str, max_bytes: int | None = None, what: str = "an OBJ file") -> bytes:
    """The bytes of a mesh file (``what`` names its kind), after checking it is a regular file of an acceptable size."""
    max_bytes = MAX_OBJ_BYTES if max_bytes is None else max_bytes
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise MeshError(f"{path}: no such file") from None
    except OSError as exc:
        raise MeshError(f"{path}: cannot read ({exc.strerror or 'not accessible'})") from None
    if stat.S_ISDIR(st.st_mode):
        raise MeshError(f"{path}: is a directory, not {what}")
    if not stat.S_ISREG(st.st_mode):
        raise MeshError(f"{path}: is {_kind_of(st.st_mode)}, not {what}")
    if st.st_size > max_bytes:
        raise MeshError(
            f"{path}: is {_size_text(st.st_size)}; OBJ files above {_size_text(max_bytes)} are refused "
            "(MAX_OBJ_BYTES in shadow_addon/core/mesh.py)"
        )
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise MeshError(f"{path}: cannot read ({exc.strerror or 'read error'})") from None
    if len(data) > max_bytes:
        raise MeshError(f"{path}: grew beyond {_size_text(max_bytes)} while being read")
    return data


def load_obj(path: str, keep_axes: bool = False, max_bytes: int | None = None) -> tuple[TriMesh, np.ndarray]:
    """Read an OBJ file into a welded :class:`TriMesh`.

    Returns ``(mesh, axis_matrix)``: the mesh in the file's raw coordinates and the 4x4
    matrix that converts them to Blender's Z-up frame (identity with ``keep_axes``).
    Raises :class:`MeshError` with a one-line message for anything unusable; what the
    reader skipped is in ``mesh.warnings`` (one line).  What is accepted and refused is
    listed in :mod:`shadow_addon.core.obj_reader`.  PLY, STL, OFF and glTF/GLB files (by extension) go
    through trimesh instead (:mod:`.mesh_formats`), into the same welded mesh.
    """
    from . import mesh_formats
    from .obj_reader import ObjError, parse

    kind = mesh_formats.format_of(path)
    data = read_obj_bytes(
        path, max_bytes, what=f"an {kind.upper()} file" if kind in ("obj", "off") else f"a {kind.upper()} file"
    )
    try:
        obj = parse(data) if kind == "obj" else mesh_formats.parse(data, kind, path)
    except (ObjError, mesh_formats.FormatError) as exc:
        raise MeshError(f"{path}: {exc}") from None
    except MemoryError:
        raise MeshError(f"{path}: not enough memory to read this file ({_size_text(len(data))})") from None
    # vertices no face uses are dropped (file order kept), then coincident positions weld
    used, compact = np.unique(obj.triangles, return_inverse=True)
    first, remap = weld_index(obj.positions[used])
    positions = obj.positions[used][first]
    triangles = remap[compact.reshape(-1, 3)]
    colors = None
    if obj.colors is not None:  # exporters write display (sRGB) values, as Blender's importer reads them
        c = np.clip(np.nan_to_num(obj.colors[used][first]), 0.0, 1.0)
        colors = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    stem = os.path.splitext(os.path.basename(path))[0]
    # the file's identity, as sidecars keep it: --scene tells a file that changed since (output.sidecar)
    identity = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest(), "reader": READER_VERSION}
    source = {"type": "obj", "path": os.path.abspath(path), "format": kind, **identity}
    mesh = TriMesh(positions, triangles, name=stem, source=source, normals=obj.normals)
    mesh.colors = colors
    mesh.warnings = list(obj.warnings)
    if len(mesh.triangles) == np.count_nonzero(mesh.degenerate_mask):
        raise MeshError(f"{path}: every face is degenerate (zero area)")
    axes = Y_UP_TO_Z_UP.copy() if mesh_formats.axes_of(kind, keep_axes) else np.eye(4)
    return mesh, axes


def floor_mesh(size: float) -> TriMesh:
    """A square of side ``size`` centred on the origin in the XY plane, facing +Z."""
    h = size / 2.0
    positions = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])
    triangles = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)
    return TriMesh(positions, triangles, name="floor", source={"type": "floor", "size": float(size)})
