"""When the add-on's GPU objects are freed: every ``gpu`` object must die before Blender's GPU module.

In the ``bpy`` module (and in ``blender -b``) a process that still holds ``gpu`` objects
when the interpreter ends frees them after Blender has shut its GPU module down: a
use-after-free at exit (seen as SIGSEGV, exit code 139).  :func:`free_gpu` frees all of
them (the render engine's job, the overlay's renderers and batches, every module-level
cache of shaders, batches and textures, and any other live renderer) and runs:

- at process exit, from an ``atexit`` function added by :func:`register`.  ``atexit``
  runs the last added function first, and ``bpy`` adds its own shutdown (``bpy_atexit``,
  which calls ``WM_exit_ex`` and ends the GPU module) when Blender's Python starts, before
  any add-on registers; so this one runs while the GPU module is alive (``tests/test_exit.py``
  checks it, and that the exit code is 0);
- before a file is loaded (``load_pre``): the old file's renderers have nothing left to draw;
- when the add-on is disabled (:func:`unregister`, last).

The render engine's job (:data:`.state.RENDER_JOB`) is also freed when a render job ends
(``render_complete``, which fires once per job in background mode too, after the last
frame; ``render_cancel``) and when one starts (``render_init``: nothing from an
interrupted job is reused).  A still's job is freed by the engine itself at the end of
its frame.
"""

from __future__ import annotations

import atexit

import bpy
from bpy.app.handlers import persistent

from ..core import gpu_util
from .state import RENDER_JOB, STATE


def free_gpu() -> None:
    """Free every GPU object the add-on holds; the next draw or render makes what it needs again."""
    RENDER_JOB.free()
    STATE.free()
    gpu_util.free_all()


def _at_exit() -> None:
    try:
        free_gpu()
    except Exception as exc:  # noqa: BLE001 - never raise at exit, still free the rest
        print(f"Shadow Toolkit: freeing GPU objects at exit: {exc}")
        gpu_util.free_all()


@persistent
def on_load_pre(*_args) -> None:
    free_gpu()


@persistent
def on_render_job_edge(*_args) -> None:
    """A render job starts or ends: drop the engine's renderer and mesh caches."""
    RENDER_JOB.free()


_APP_HANDLERS = (
    ("load_pre", on_load_pre),
    ("render_init", on_render_job_edge),
    ("render_complete", on_render_job_edge),
    ("render_cancel", on_render_job_edge),
)


def register() -> None:
    for name, fn in _APP_HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn not in handlers:
            handlers.append(fn)
    atexit.register(_at_exit)


def unregister() -> None:
    atexit.unregister(_at_exit)
    for name, fn in _APP_HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        while fn in handlers:
            handlers.remove(fn)
    free_gpu()
    # this copy of the modules is being unloaded: its core caches' exit hook goes too
    # (a renderer made after re-enabling registers the new copy's)
    gpu_util.cancel_free_at_exit()
