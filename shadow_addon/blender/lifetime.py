"""When the add-on's GPU objects are freed: every ``gpu`` object must die before Blender's GPU module.

A ``gpu`` object still alive when Python clears its modules at exit can be freed after
Blender has ended its GPU module: a use-after-free at exit (SIGSEGV, exit code 139).
:func:`free_gpu` frees all of them (the render engine's job, the overlay's renderers and
batches, every module-level cache of shaders, batches and textures, and any other live
renderer) and runs:

- at process exit, from an ``atexit`` function added by :func:`register`.  How the ``bpy``
  module (5.0.1) shuts down, measured with gdb: the ``atexit`` functions run first, last
  added first (``import bpy`` adds ``addon_utils.disable_all``, so it runs after this one
  and unregisters every add-on); the GPU module ends only later, when Python clears the
  ``bpy`` module (``WM_exit_ex`` -> ``GPU_exit``); then a last garbage collection frees what
  reference cycles held.  So this runs while the GPU module is alive, and does not depend on
  the order Python clears modules in or on what Blender disables (``tests/test_exit.py``
  checks the caches are empty right after it, and the exit code);
- before a file is loaded (``load_pre``): the old file's renderers have nothing left to draw;
- when the add-on is disabled (:func:`unregister`, first).

The render engine's renderer and mesh caches (:data:`.state.RENDER_JOB`) are kept from render
to render and freed only by :func:`free_gpu`.  The handlers here tell it what happens meanwhile:
``depsgraph_update_post`` which objects' geometry changed and whether materials may have
(:meth:`~.state.RenderJob.note_updates`), ``undo_post`` / ``redo_post`` that every mesh must be
verified, ``render_init`` / ``render_complete`` / ``render_cancel`` where a render job begins and
ends (its counts and its once-per-job warnings).
"""

from __future__ import annotations

import atexit

from bpy.app.handlers import persistent

from ..core import gpu_context, gpu_util
from .state import RENDER_JOB, STATE, add_app_handlers, remove_app_handlers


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
def on_render_init(*_args) -> None:
    """A render job starts: its counts and once-per-job warnings start empty (the caches stay); the
    Workbench frame that makes a GPU context (inside the engine's first render) is not a job."""
    if not gpu_context.making_context():
        RENDER_JOB.begin_job()


@persistent
def on_render_end(*_args) -> None:
    """A render job ended or was cancelled: its counts go to ``RENDER_JOB.last`` (the caches stay)."""
    if not gpu_context.making_context():
        RENDER_JOB.end_job()


@persistent
def on_depsgraph_update(_scene, depsgraph) -> None:
    """Objects moved or edited, materials changed: tell the engine's caches (cheap: no mesh is read)."""
    RENDER_JOB.note_updates(depsgraph)


@persistent
def on_undo(*_args) -> None:
    RENDER_JOB.note_undo()


_APP_HANDLERS = (
    ("load_pre", on_load_pre),
    ("render_init", on_render_init),
    ("render_complete", on_render_end),
    ("render_cancel", on_render_end),
    ("depsgraph_update_post", on_depsgraph_update),
    ("undo_post", on_undo),
    ("redo_post", on_undo),
)


def register() -> None:
    add_app_handlers(_APP_HANDLERS)
    atexit.register(_at_exit)


def unregister() -> None:
    atexit.unregister(_at_exit)
    remove_app_handlers(_APP_HANDLERS)
    free_gpu()
    # this copy of the modules is being unloaded: its core caches' exit hook goes too
    # (a renderer made after re-enabling registers the new copy's)
    gpu_util.cancel_free_at_exit()
