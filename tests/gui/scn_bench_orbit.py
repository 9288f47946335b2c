"""Scenario of scripts/bench_orbit.py: the demo scene orbited 2 degrees per redraw under each shading setup, in one
window; the redraw intervals (a POST_PIXEL handler's perf_counter, Driver.draws) go to result.json."""

import math
import os

import bpy
from mathutils import Quaternion

STEPS = int(os.environ.get("BENCH_STEPS", "16"))
SETUPS = [
    ("Solid", "SOLID", None, False, False),
    ("Solid + Workbench shadow", "SOLID", None, True, False),
    ("Shadows over Blender (overlay)", "SOLID", None, False, True),
    ("Rendered: Shadow Toolkit", "RENDERED", "SHADOW_TOOLKIT", False, False),
    ("Rendered: EEVEE", "RENDERED", "BLENDER_EEVEE_NEXT", False, False),
    ("Rendered: Workbench", "RENDERED", "BLENDER_WORKBENCH", False, False),
]


def scenario(d):
    area = d.area()
    region = d.region(area)
    space = area.spaces.active
    bpy.data.objects.remove(bpy.data.objects["Cube"])
    with d.override(area):
        bpy.ops.shadowtk.add_demo_scene()
    scene = bpy.context.scene
    settings = scene.shadow_toolkit
    rv3d = space.region_3d
    rv3d.view_distance *= 0.8
    key = region.as_pointer()
    results = {}
    for label, shading, engine, wb_shadow, overlay in SETUPS:
        if engine:
            scene.render.engine = engine
        space.shading.type = shading
        space.shading.show_shadows = wb_shadow
        settings.overlay = overlay
        yield from d.stable(area, name=label)  # EEVEE compiles its shaders first
        step = Quaternion((0.0, 0.0, 1.0), math.radians(2.0))
        times = []
        for _ in range(STEPS):
            n = len(d.draws.get(key, ()))
            rv3d.view_rotation = step @ rv3d.view_rotation
            area.tag_redraw()
            while len(d.draws.get(key, ())) == n:
                yield 0.0
            times.append(d.draws[key][-1])
        gaps = sorted(1000.0 * (b - a) for a, b in zip(times, times[1:]))
        results[label] = {"median_ms": gaps[len(gaps) // 2], "min_ms": gaps[0], "max_ms": gaps[-1], "n": len(gaps)}
        d.log(f"{label}: median {results[label]['median_ms']:.0f} ms")
    d.record("orbit", results)
    d.record("overlay_stats", dict(d.state.stats))
