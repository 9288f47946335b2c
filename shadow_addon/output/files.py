"""Writing results: PNG image, JSON sidecar, NPZ passes — each atomically.

Every writer writes to a temporary name in the destination folder and renames it into
place, so an interrupted or failed render never leaves a half-written file under the
final name.  PNGs are written by Blender's own image writer (no extra dependency); the
temporary Image datablock is removed again so a user's file gains nothing.
"""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager

import numpy as np


@contextmanager
def atomic_path(path: str, suffix: str = ""):
    """Yield a temporary path next to ``path``; on success rename it to ``path``, else delete it."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp" + suffix, dir=folder)
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get a normal file's mode
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class OutputFolderError(ValueError):
    """The output folder cannot take the run's files; ``str()`` is one line naming it."""


def check_output_folder(path: str) -> str:
    """Make ``path`` (and its parents) if missing and prove a file can be written there; return it.

    Called before any render, so an unusable ``--out`` is found before minutes of rendering, in words
    that name the folder (not a temporary file).  A probe file is made and removed: permission bits
    say nothing for root, and a read-only file system shows only on writing.
    """
    if not path or not path.strip():
        raise OutputFolderError("--out '' names no folder (use --out . for the current one)")
    if os.path.exists(path) and not os.path.isdir(path):
        raise OutputFolderError(f"--out {path}: is a file, not a folder")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise OutputFolderError(f"--out {path}: cannot write the output folder ({exc.strerror or exc})") from None
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-probe.", dir=path)
    except OSError as exc:
        raise OutputFolderError(f"--out {path}: cannot write to the output folder ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_png(path: str, rgba8: np.ndarray) -> None:
    """Write an (H, W, 4) uint8 image, row 0 at the top, as an 8-bit RGBA PNG."""
    import bpy

    h, w = rgba8.shape[:2]
    img = bpy.data.images.new("__shadow_toolkit_out", w, h, alpha=True, float_buffer=False)
    try:
        # Blender images store row 0 at the bottom; pixel values of a byte image are written as-is
        img.pixels.foreach_set((rgba8[::-1].astype(np.float32) / 255.0).ravel())
        with atomic_path(path, ".png") as tmp:
            img.filepath_raw = tmp
            img.file_format = "PNG"
            try:
                img.save()
            except RuntimeError as exc:  # Blender reports write failures as RuntimeError
                raise OSError(f"{path}: cannot write PNG ({str(exc).strip()})") from exc
    finally:
        bpy.data.images.remove(img)


def read_image(path: str) -> np.ndarray:
    """Any image Blender reads, as (H, W, 4) float32 pixels, row 0 at the top.

    Byte images (PNG) come back as stored (0..1); float images (OpenEXR) as linear values.
    The temporary Image datablock is removed again.
    """
    import bpy

    img = bpy.data.images.load(path, check_existing=False)
    try:
        w, h = img.size
        px = np.empty(w * h * 4, np.float32)
        img.pixels.foreach_get(px)
    finally:
        bpy.data.images.remove(img)
    return px.reshape(h, w, 4)[::-1].copy()


def read_png(path: str) -> np.ndarray:
    """Read a PNG back as (H, W, 4) uint8, row 0 at the top (for tests and compare sheets)."""
    return np.round(read_image(path) * 255.0).astype(np.uint8)


def write_json(path: str, data: dict) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2, default=_json_default)
            fh.write("\n")


def write_npz(path: str, arrays: dict) -> None:
    """Float32 arrays in one compressed NPZ."""
    with atomic_path(path, ".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **{k: np.asarray(v, dtype=np.float32) for k, v in arrays.items()})


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
