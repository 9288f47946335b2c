"""Scenario: F12 pressed again and again in a real window, the engine's work kept in between (see test_f12.py).

Each F12 is a render job with its own GPU context (Blender frees it after the job); the engine keeps its
batches and mesh caches and frees its framebuffers at the end of each frame.  Pictures are read from
Render Result and compared with a fresh render (the engine's job freed first).
"""

import os

import bpy
import numpy as np

KEEP_FRAMEBUFFERS = False
"""True only in the by-hand experiment: what happens if framebuffers are kept across render jobs."""


def scenario(d):
    area = d.area()
    view = d.region(area)
    cx, cy = view.x + view.width // 2, view.y + view.height // 2
    state = d.module("shadow_addon.blender.state")
    job = state.RENDER_JOB
    if KEEP_FRAMEBUFFERS:
        state.RenderJob.release_context = lambda self: None
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    with d.override(area):
        bpy.ops.shadowtk.add_demo_scene()
    s = bpy.context.scene
    s.render.engine = "SHADOW_TOOLKIT"
    s.render.resolution_x, s.render.resolution_y, s.render.resolution_percentage = 160, 120, 100
    s.render.image_settings.file_format = "OPEN_EXR"
    s.shadow_toolkit.technique = "shadow-map"
    yield from d.redraw(area, 2)

    def f12(label):
        yield from d.key("F12", cx, cy)
        yield 0.5
        t = 0.0
        while bpy.app.is_job_running("RENDER"):
            yield 0.1
            t += 0.1
            d.check(t < 120, "the F12 render job did not end within 120 s")
        yield 0.3
        path = os.path.join(d.out, f"{label}.exr")
        bpy.data.images["Render Result"].save_render(path)
        img = bpy.data.images.load(path)
        px = np.array(img.pixels[:], np.float32)
        bpy.data.images.remove(img)
        d.record(f"job_{label}", {k: v for k, v in job.last.items() if v})
        d.record(f"held_{label}", len(job))
        pictures[label] = px

    pictures = {}
    yield from f12("first")
    yield from f12("second")
    mover = next(o for o in bpy.data.objects if "Dodecahedron" in o.name)
    mover.location.x += 0.4
    yield from d.redraw(area, 2)  # the depsgraph handler sees the move
    yield from f12("moved")
    job.free()
    yield from f12("fresh")
    d.record("second_vs_first", float(np.abs(pictures["second"] - pictures["first"]).max()))
    d.record("moved_vs_fresh", float(np.abs(pictures["moved"] - pictures["fresh"]).max()))
    d.record("moved_vs_first", float(np.abs(pictures["moved"] - pictures["first"]).max()))
    d.record("mean_first", float(pictures["first"].mean()))
