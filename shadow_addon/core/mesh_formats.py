"""PLY, STL, OFF and glTF/GLB meshes through trimesh, into the same welded :class:`~.mesh.TriMesh` as OBJ.

Scans and CAD exports arrive in these formats far more often than as OBJ.  trimesh reads them
where it is installed (the project's venv installs it); a stock Blender has no trimesh, keeps OBJ
through the project's own reader (:mod:`.obj_reader`) and refuses the other formats in one line
that says they need trimesh.

trimesh is used with ``process=False`` and nothing that needs scipy or Pillow: its processing
(merging, repairs) imports scipy and texture decoding imports Pillow, which the plain wheel has
neither of (PLATFORM.md, "Meshes").  What the file holds is taken as trimesh gives it: positions,
faces, the file's vertex normals (when it has them: trimesh keeps them in its cache; they are
never computed here, which would reach for scipy) and vertex colours (8-bit, read as sRGB the way
the OBJ reader reads its colours).  :func:`parse` returns the OBJ reader's own
:class:`~.obj_reader.ObjData` after the same checks (NaN, infinite or huge coordinates, faces
beyond the vertices, no faces), so :func:`~.mesh.load_obj` welds and checks every format in one
place, and each failure is one :class:`~.mesh.MeshError` line naming the file.  Anything trimesh
raises on a broken file (a truncated PLY, a GLB without its JSON) becomes one line too.

Axes follow Blender's own importers: glTF is Y-up by its specification and is turned Z-up (like
the OBJ default), PLY, STL and OFF keep their axes (Blender's PLY and STL importers default to
forward Y, up Z: no conversion); ``keep_axes`` keeps every file's axes.
"""

from __future__ import annotations

import io
import os
import re
import struct
import warnings

import numpy as np

from .obj_reader import MAX_COORDINATE, ObjData

FORMATS = {".ply": "ply", ".stl": "stl", ".off": "off", ".glb": "glb", ".gltf": "gltf"}
"""File extension -> trimesh file type of every format read through trimesh."""

Y_UP = {"glb", "gltf"}
"""Formats whose specification says Y is up (turned Z-up unless ``keep_axes``)."""

NEEDS_TRIMESH = (
    "PLY, STL, OFF and glTF/GLB files need trimesh (pip install trimesh), which this Python lacks; OBJ needs nothing"
)
"""The one line (after the file name) a Python without trimesh answers for those formats."""


def format_of(path: str) -> str:
    """``"obj"`` for OBJ (and any extension the OBJ reader is asked to try), else the trimesh file type."""
    return FORMATS.get(os.path.splitext(path)[1].lower(), "obj")


def have_trimesh() -> bool:
    """Whether trimesh can be imported here (a stock Blender: no)."""
    try:
        _trimesh()
    except ImportError:
        return False
    return True


def file_patterns() -> str:
    """The import dialog's filter: ``*.obj`` alone without trimesh, every format with it."""
    exts = [".obj", *FORMATS] if have_trimesh() else [".obj"]
    return ";".join(f"*{e}" for e in exts)


def _trimesh():
    import logging

    import trimesh

    log = logging.getLogger("trimesh")
    if not log.handlers:  # trimesh logs warnings with no handler: Python would print them on stderr
        log.addHandler(logging.NullHandler())
        log.propagate = False
    return trimesh


class FormatError(ValueError):
    """The file is unusable; ``str()`` is one line (the loader puts the file's name in front)."""


def parse(data: bytes, kind: str, path: str) -> ObjData:
    """A PLY, STL, OFF or glTF/GLB file's bytes -> positions, triangles, corner normals and colours, checked.

    ``kind`` is the trimesh file type (:func:`format_of`); ``path`` only resolves a ``.gltf`` file's
    external buffers.  Colours are 0..1 display (sRGB) values, as the OBJ reader returns them.
    """
    try:
        trimesh = _trimesh()
    except ImportError:
        raise FormatError(NEEDS_TRIMESH) from None
    if not data:
        raise FormatError("file is empty")
    if kind == "stl":
        _check_binary_stl(data)
    try:
        resolver = trimesh.resolvers.FilePathResolver(path) if kind == "gltf" else None
        with warnings.catch_warnings(), np.errstate(all="ignore"):  # a broken file's numbers: checked below
            warnings.simplefilter("ignore")  # trimesh's loaders warn on what they read past (np.fromstring)
            scene = trimesh.load_scene(io.BytesIO(data), file_type=kind, process=False, resolver=resolver)
            parts = _parts(scene, trimesh)
    except MemoryError:
        raise FormatError(f"not enough memory to read this {kind.upper()} file") from None
    except Exception as exc:  # noqa: BLE001 - trimesh's loaders raise anything on a broken file
        raise FormatError(f"not a readable {kind.upper()} file ({_reason(exc)})") from None
    with np.errstate(all="ignore"):  # NaN and huge values are refused by name in _combine, not warned about
        return _combine(kind, parts)


_PYTHON_WORDS = re.compile(
    r"reshape|array|ndarray|numpy|dtype|invalid literal|could not convert|index \d+|out of bounds|unpack|buffer|"
    r"axis|object|NoneType|\bint\(|\bfloat\(|\bstr\b|bytes|Error|Exception|argument|attribute|iterat|\bkey\b",
    re.I,
)


def _reason(exc: Exception) -> str:
    """trimesh's own words on a broken file ("PLY is unexpected length!"), or plain ones where the message
    is Python's or numpy's ("cannot reshape array of size ...") and would tell a user nothing."""
    text = " ".join(str(exc).split()).rstrip("!.")
    if not text or _PYTHON_WORDS.search(text) or len(text) > 100:
        return "damaged or truncated data"
    return text[0].lower() + text[1:] if text[:2] != text[:2].upper() else text


def _check_binary_stl(data: bytes) -> None:
    """A binary STL's header counts its triangles: a file of another length is truncated (trimesh says nothing)."""
    if data[:5].lower() == b"solid" and b"facet" in data[:1000]:
        return  # ASCII STL
    if len(data) < 84:
        raise FormatError(f"a binary STL needs at least 84 bytes, the file has {len(data)}")
    (count,) = struct.unpack("<I", data[80:84])
    if count == 0:
        raise FormatError("the STL holds no triangles")
    if len(data) < 84 + 50 * count:
        raise FormatError(
            f"truncated: the STL header counts {count} triangles, the file holds {(len(data) - 84) // 50}"
        )


def _parts(scene, trimesh) -> list[tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]]:
    """``(positions, faces, vertex normals or None, vertex colours or None)`` of every triangle mesh in
    the scene, placed by its node's transform (a glTF scene graph; identity for the other formats)."""
    parts = []
    for node in scene.graph.nodes_geometry:
        matrix, name = scene.graph[node]
        geom = scene.geometry.get(name)
        if not isinstance(geom, trimesh.Trimesh):
            continue  # point clouds, paths: no surface
        matrix = np.asarray(matrix, np.float64)
        v = np.asarray(geom.vertices, np.float64).reshape(-1, 3)
        f = np.asarray(geom.faces, np.int64).reshape(-1, 3)
        normals = None
        if "vertex_normals" in geom._cache:  # given by the file; never computed (that needs scipy)
            normals = np.asarray(geom._cache["vertex_normals"], np.float64).reshape(-1, 3)
            if len(normals) != len(v):
                normals = None
            else:
                normals = normals @ np.linalg.inv(matrix[:3, :3])  # row vectors times inverse = inverse transpose
        colors = None
        if geom.visual.kind == "vertex":
            colors = np.asarray(geom.visual.vertex_colors, np.float64)[:, :3] / 255.0
            if len(colors) != len(v):
                colors = None
        parts.append((v @ matrix[:3, :3].T + matrix[:3, 3], f, normals, colors))
    return parts


def _combine(kind: str, parts) -> ObjData:
    if not parts:
        raise FormatError("no triangle mesh (its scene holds none)" if kind in Y_UP else "no faces")
    for p in parts:
        if len(p[1]) and (p[1].min() < 0 or p[1].max() >= len(p[0])):
            bad = int(p[1].max() if p[1].max() >= len(p[0]) else p[1].min())
            raise FormatError(f"face refers to vertex {bad}, but the file has {len(p[0])} vertices")
    offsets = np.cumsum([0] + [len(p[0]) for p in parts])
    positions = np.concatenate([p[0] for p in parts])
    faces = np.concatenate([p[1] + o for p, o in zip(parts, offsets)])
    if len(faces) == 0:
        raise FormatError("no faces")
    normals = np.concatenate([p[2] for p in parts]) if all(p[2] is not None for p in parts) else None
    colors = np.concatenate([p[3] for p in parts]) if all(p[3] is not None for p in parts) else None
    used = np.unique(faces)
    bad = ~np.all(np.isfinite(positions[used]), axis=1)
    if bad.any():
        raise FormatError(f"vertex {int(used[np.argmax(bad)])} has NaN or infinite coordinates")
    huge = np.abs(positions[used]).max(axis=1) > MAX_COORDINATE
    if huge.any():
        v = int(used[np.argmax(huge)])
        raise FormatError(
            f"vertex {v} has a coordinate beyond {MAX_COORDINATE:g} ({np.abs(positions[v]).max():.3g}), "
            "too large to render"
        )
    out = ObjData(positions, faces, colors=colors)
    if normals is not None:
        n = normals[faces]  # per corner, before welding: a seam keeps both sides' normals
        length = np.linalg.norm(n, axis=-1, keepdims=True)
        if np.all(np.isfinite(length)) and np.all(length > 0):
            out.normals = n / length
        else:
            out.warnings.append("ignored the file's vertex normals (some are zero or not finite)")
    return out


def axes_of(kind: str, keep_axes: bool) -> bool:
    """Whether a file of ``kind`` is turned from Y-up to Z-up (OBJ and glTF, unless ``keep_axes``)."""
    return not keep_axes and kind in ("obj", *Y_UP)
