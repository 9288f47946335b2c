"""Writing results: PNG image, JSON sidecar, NPZ passes — each atomically, a render's files as a whole.

Every writer writes to a temporary name in the destination folder and renames it into
place, so an interrupted or failed render never leaves a half-written file under the
final name.  :class:`OutputSet` goes one step further for a render's several files (PNG,
extra pictures, NPZ, JSON sidecar): all are written to temporaries, then renamed together,
so a folder holds a render's whole set or none of it.  :func:`interrupt_guard` turns SIGINT
and SIGTERM into :class:`Interrupted`, raised where the run is, except while files are
written or renamed (:func:`held_signals`): there the signal waits until the set is whole or
gone.  Temporaries left when the guard ends are removed.  PNGs are written by Blender's own
image writer (no extra dependency); the temporary Image datablock is removed again so a
user's file gains nothing.
"""

from __future__ import annotations

import json
import os
import signal
import tempfile
import threading
from contextlib import contextmanager

import numpy as np

_TEMPS: set[str] = set()
"""Temporary files of this process not yet renamed into place or removed."""

_hold = 0  # depth of held_signals(): a signal arriving inside waits for the outermost to end
_pending: int | None = None  # the first signal received under interrupt_guard
_raised = False  # Interrupted was raised once: later signals are swallowed while the run unwinds


class Interrupted(BaseException):
    """SIGINT or SIGTERM reached a guarded run (a BaseException like KeyboardInterrupt: no ``except
    Exception`` swallows it)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum
        self.name = signal.Signals(signum).name
        self.exit_code = 128 + signum


def _on_signal(signum, frame) -> None:
    global _pending, _raised
    if _pending is None:
        _pending = signum
    if _hold or _raised:
        return
    _raised = True
    raise Interrupted(signum)


def signal_received() -> int | None:
    """The signal a guarded run received (None: none): an error raised while it unwinds is the signal's."""
    return _pending


@contextmanager
def held_signals():
    """Defer a guarded run's SIGINT/SIGTERM until the block ends (then :class:`Interrupted` is raised)."""
    global _hold
    if threading.current_thread() is not threading.main_thread():  # signals only ever reach the main thread
        yield
        return
    _hold += 1
    try:
        yield
    finally:
        _hold -= 1
    _release()


def _release() -> None:
    """Raise the signal that arrived while held, once the outermost hold has ended."""
    global _raised
    if _hold == 0 and _pending is not None and not _raised and _guarded():
        _raised = True
        raise Interrupted(_pending)


_guards = 0


def _guarded() -> bool:
    return _guards > 0


@contextmanager
def interrupt_guard():
    """SIGINT and SIGTERM raise :class:`Interrupted` in the main thread for the block's duration.

    On leaving, the previous handlers come back and temporaries still on disk are removed. Outside
    the main thread (signals cannot be handled there) the block runs unguarded.
    """
    global _guards, _pending, _raised
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    if _guards == 0:
        _pending, _raised = None, False
    for s in old:
        signal.signal(s, _on_signal)
    _guards += 1
    try:
        yield
    finally:
        _guards -= 1
        for s, handler in old.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        remove_temporaries()


def remove_temporaries() -> None:
    """Delete every temporary this process made and did not rename (an interrupted write's)."""
    for tmp in list(_TEMPS):
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        except OSError:
            continue
        _TEMPS.discard(tmp)


def _temporary(path: str, suffix: str) -> str:
    """A new empty temporary next to ``path`` (same folder: the rename is atomic), registered."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    with held_signals():
        fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp" + suffix, dir=folder)
        os.close(fd)
        _TEMPS.add(tmp)
    return tmp


def _place(tmp: str, path: str) -> None:
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get a normal file's mode
    os.replace(tmp, path)
    _TEMPS.discard(tmp)


def _drop(tmp: str) -> None:
    if os.path.exists(tmp):
        os.unlink(tmp)
    _TEMPS.discard(tmp)


@contextmanager
def atomic_path(path: str, suffix: str = ""):
    """Yield a temporary path next to ``path``; on success rename it to ``path``, else delete it."""
    tmp = _temporary(path, suffix)
    with held_signals():
        try:
            yield tmp
            _place(tmp, path)
        except BaseException:
            _drop(tmp)
            raise


class OutputSet:
    """The files of one render, written to temporaries and renamed into place together.

    ``with OutputSet() as out: out.png(...); out.npz(...); out.json(...)`` — on leaving the block
    without an error every file is renamed to its name, in the order written (the sidecar last);
    on an error, or an interrupt, every temporary is removed and no file of the set appears.
    Signals are held for the whole block: writing takes a fraction of a render, and a set is
    then never split.
    """

    def __init__(self):
        self._items: list[tuple[str, str]] = []
        self._held = None

    def __enter__(self) -> OutputSet:
        self._held = held_signals()
        self._held.__enter__()
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        try:
            if kind is None:
                self._commit()
        finally:
            self._discard()  # after an error, or a commit that failed half-way: no temporary stays
            held, self._held = self._held, None
            held.__exit__(None, None, None)  # ends the hold; raises a signal that waited, if any
        return False

    def _commit(self) -> None:
        placed = []
        try:
            for tmp, path in self._items:
                _place(tmp, path)
                placed.append(path)
        except BaseException:
            for path in placed:  # a set is whole or not there: take back what was renamed
                if os.path.exists(path):
                    os.unlink(path)
            raise
        self._items = []

    def _discard(self) -> None:
        for tmp, _ in self._items:
            _drop(tmp)
        self._items = []

    def _add(self, path: str, suffix: str) -> str:
        tmp = _temporary(path, suffix)
        self._items.append((tmp, path))
        return tmp

    def png(self, path: str, rgba8: np.ndarray) -> None:
        _save_png(self._add(path, ".png"), rgba8, path)

    def json(self, path: str, data: dict) -> None:
        _save_json(self._add(path, ""), data)

    def npz(self, path: str, arrays: dict) -> None:
        _save_npz(self._add(path, ".npz"), arrays)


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
    with atomic_path(path, ".png") as tmp:
        _save_png(tmp, rgba8, path)


def _save_png(tmp: str, rgba8: np.ndarray, path: str) -> None:
    import bpy

    h, w = rgba8.shape[:2]
    img = bpy.data.images.new("__shadow_toolkit_out", w, h, alpha=True, float_buffer=False)
    try:
        # Blender images store row 0 at the bottom; pixel values of a byte image are written as-is
        img.pixels.foreach_set((rgba8[::-1].astype(np.float32) / 255.0).ravel())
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
        _save_json(tmp, data)


def _save_json(tmp: str, data: dict) -> None:
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=2, default=_json_default)
        fh.write("\n")


def write_npz(path: str, arrays: dict) -> None:
    """Float32 arrays in one compressed NPZ."""
    with atomic_path(path, ".npz") as tmp:
        _save_npz(tmp, arrays)


def _save_npz(tmp: str, arrays: dict) -> None:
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
