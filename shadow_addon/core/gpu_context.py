"""Make Blender's ``gpu`` module usable, in the foreground or in background mode.

In background mode (``blender -b`` or ``import bpy``) every ``gpu`` call raises
``SystemError`` until a GPU context exists.  Blender 5.0 has no public call that
creates one, but rendering one tiny frame with the Workbench engine does, and the
context then stays for the life of the process.  Newer Blenders may grow
``gpu.init()``; it is used first where it exists.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from contextlib import contextmanager

import bpy
import gpu

_READY = False
_CTX_SCENE = "__shadow_toolkit_ctx"
_MAKING = False  # True while the tiny Workbench frame renders (see making_context)


def making_context() -> bool:
    """True while :func:`ensure_gpu` renders its tiny Workbench frame.  That render can happen inside
    another one (the engine's first F12 in background mode, where it asks for no GPU context of its
    own): render handlers use this to leave the outer render job's bookkeeping alone."""
    return _MAKING


class GPUContextError(RuntimeError):
    """No GPU context could be made; the message names what is missing."""


def _usable() -> bool:
    try:
        gpu.types.Buffer("FLOAT", 1)
        gpu.platform.renderer_get()
    except SystemError:
        return False
    return True


def _diagnose() -> str:
    """Say which piece of the platform is probably missing."""
    import ctypes.util

    missing = [
        lib
        for lib, pkg in (("EGL", "libegl1 libegl-mesa0"), ("GL", "libgl1-mesa-dri libglx-mesa0"))
        if ctypes.util.find_library(lib) is None
    ]
    if missing:
        return (
            "no GPU context: the system libraries "
            + ", ".join("lib" + m for m in missing)
            + " are missing (Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libglx-mesa0)"
        )
    if shutil.which("nvidia-smi") is None and not _has_mesa_driver():
        return "no GPU context: no OpenGL driver found (install Mesa: libgl1-mesa-dri)"
    return "no GPU context: Blender could not create an OpenGL/EGL context on this machine"


def _has_mesa_driver() -> bool:
    import glob

    return bool(glob.glob("/usr/lib/*/dri/*swrast*") or glob.glob("/usr/lib/*/dri/*.so"))


def ensure_gpu() -> str:
    """Make sure ``gpu`` calls work; return the renderer string.

    Idempotent and cheap after the first call.  Raises :class:`GPUContextError`
    with a one-line reason when no context can be made.
    """
    global _READY
    if _READY or _usable():
        _READY = True
        return gpu.platform.renderer_get()
    init = getattr(gpu, "init", None)
    if init is not None:
        try:
            init()
        except Exception:  # noqa: BLE001 - fall back to the render trick below
            pass
    if not _usable():
        with _quiet_egl_probe():
            _render_tiny_frame()
    if not _usable():
        raise GPUContextError(_diagnose())
    _READY = True
    return gpu.platform.renderer_get()


@contextmanager
def _quiet_egl_probe():
    """Hold back stderr (file descriptor 2) while the context is made, then replay it.

    Mesa prints ``EGL_BAD_MATCH`` lines while Blender probes EGL configurations: noise
    that would bury the one-line errors our scripts promise.  Everything else printed
    meanwhile is passed through.
    """
    try:
        saved = os.dup(2)
    except OSError:  # no usable stderr: nothing to hide
        yield
        return
    with tempfile.TemporaryFile() as tmp:
        sys.stderr.flush()
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode("utf-8", "replace")
            kept = [line for line in text.splitlines() if "EGL_BAD_MATCH" not in line and line.strip()]
            if kept:
                print("\n".join(kept), file=sys.stderr)


def _render_tiny_frame() -> None:
    """Render 8x8 pixels with Workbench in a throw-away scene (leaves the user's scenes alone)."""
    global _MAKING
    scene = bpy.data.scenes.new(_CTX_SCENE)
    cam_data = bpy.data.cameras.new(_CTX_SCENE)
    cam = bpy.data.objects.new(_CTX_SCENE, cam_data)
    try:
        scene.collection.objects.link(cam)
        scene.camera = cam
        scene.render.engine = "BLENDER_WORKBENCH"
        scene.render.resolution_x = scene.render.resolution_y = 8
        scene.render.resolution_percentage = 100
        _MAKING = True
        try:
            bpy.ops.render.render(scene=scene.name)
        except RuntimeError as exc:
            raise GPUContextError(f"no GPU context: the Workbench render failed ({exc})") from exc
    finally:
        _MAKING = False
        bpy.data.objects.remove(cam)
        bpy.data.cameras.remove(cam_data)
        bpy.data.scenes.remove(scene)
