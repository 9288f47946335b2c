"""Scenario of scripts/bench_orbit.py: the demo scene orbited 2 degrees per redraw under each shading setup, in one
window; the redraw intervals (a POST_PIXEL handler's perf_counter, Driver.draws) go to result.json.  The setups
take turns, ``BENCH_ROUNDS`` (5) rounds of ``BENCH_STEPS`` (16) redraws each, so the machine's changing load
falls on all of them, each round starting one setup later than the last; each round's median is kept for ratios
taken within one round.  ``BENCH_SKIP``: setups left out (labels, comma-separated).

Each step tags the 3D view's main region for a redraw, as Blender's own orbit does (tagging the area redrew its
header and toolbar too: Solid 96 against 114-120 ms a redraw here).

Where the toolkit's share of a redraw goes is recorded too: the region's size, the overlay's frame counters of
each setup (renders, navigation renders, refines, blits, prepared) and the median wall time of each redraw spent in
the overlay's two draw handlers (``PRE_VIEW`` renders, ``POST_VIEW`` draws), in ``overlay.draw_view`` (``prepare``:
the ``PRE_VIEW`` call) and, inside it, in ``request.build`` (scene sync), the renderer and the blit (wrappers put
on the module's functions; the GPU work lands wherever llvmpipe finishes it, mostly in the renderer, and what the
last pass leaves queued in whatever Blender draws next)."""

import math
import os
import time

import bpy
from mathutils import Quaternion

STEPS = int(os.environ.get("BENCH_STEPS", "16"))
ROUNDS = int(os.environ.get("BENCH_ROUNDS", "5"))
SETUPS = [  # label, shading, engine, Workbench's shadow, the overlay, the toolkit's technique (None: the demo's)
    ("Solid", "SOLID", None, False, False, None),
    ("Solid + Workbench shadow", "SOLID", None, True, False, None),
    ("Shadows over Blender (overlay)", "SOLID", None, False, True, None),
    ("Rendered: Shadow Toolkit", "RENDERED", "SHADOW_TOOLKIT", False, False, None),
    ("Rendered: Shadow Toolkit, shadow maps", "RENDERED", "SHADOW_TOOLKIT", False, False, "shadow-map"),
    ("Rendered: Shadow Toolkit, bare (no shadows)", "RENDERED", "SHADOW_TOOLKIT", False, False, "none"),
    ("Rendered: EEVEE", "RENDERED", "BLENDER_EEVEE_NEXT", False, False, None),
    ("Rendered: Workbench", "RENDERED", "BLENDER_WORKBENCH", False, False, None),
]
SETUPS = [s for s in SETUPS if s[0] not in os.environ.get("BENCH_SKIP", "").split(",")]


def _timed(spans: dict, name: str, fn):
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spans.setdefault(name, []).append(1000.0 * (time.perf_counter() - start))

    return wrapper


def _instrument(d, spans: dict) -> None:
    """Time the toolkit's draw and its parts (module attributes: the overlay looks them up at each call)."""
    overlay = d.module("shadow_addon.blender.overlay")
    renderer_mod = d.module("shadow_addon.render.renderer")
    draw, prepare = _timed(spans, "draw_view", overlay.draw_view), _timed(spans, "prepare", overlay.draw_view)
    overlay.draw_view = lambda *a, **k: (prepare if k.get("prepare") else draw)(*a, **k)  # PRE_VIEW: prepare
    pre = _timed(spans, "PRE_VIEW handler", overlay._overlay_draw)
    post = _timed(spans, "POST_VIEW handler", overlay._overlay_draw)
    overlay._overlay_draw = lambda prepare: (pre if prepare else post)(prepare)
    overlay.request.build = _timed(spans, "request.build", overlay.request.build)
    overlay.blit = _timed(spans, "blit", overlay.blit)
    renderer_mod.Renderer.render = _timed(spans, "render", renderer_mod.Renderer.render)


def _median(values) -> float:
    values = sorted(values)
    return round(values[len(values) // 2], 1) if values else 0.0


def _summary(gaps) -> dict:
    gaps = sorted(gaps)
    return {"median_ms": gaps[len(gaps) // 2], "min_ms": gaps[0], "max_ms": gaps[-1], "n": len(gaps)}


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
    demo_technique = settings.technique
    spans: dict = {}
    _instrument(d, spans)
    gaps = {label: [] for label, *_ in SETUPS}
    rounds = {label: [] for label, *_ in SETUPS}  # each round's median, for ratios within a round
    toolkit = {label: {} for label, *_ in SETUPS}
    frames = {label: {} for label, *_ in SETUPS}
    step = Quaternion((0.0, 0.0, 1.0), math.radians(2.0))
    for r in range(ROUNDS):  # interleaved: a change of the machine's load falls on every setup alike
        # each round starts one setup later: what a setup leaves behind (EEVEE's memory, a shading switch) falls
        # on a different successor each round, not always on the same one
        for label, shading, engine, wb_shadow, overlay, technique in (
            SETUPS[r % len(SETUPS) :] + SETUPS[: r % len(SETUPS)]
        ):
            settings.technique = technique or demo_technique
            if engine:
                scene.render.engine = engine
            space.shading.type = shading
            space.shading.show_shadows = wb_shadow
            settings.overlay = overlay
            yield from d.stable(area, name=label)  # EEVEE compiles its shaders first
            times = []
            spans.clear()
            stats0 = dict(d.state.stats)
            for _ in range(STEPS):
                n = len(d.draws.get(key, ()))
                rv3d.view_rotation = step @ rv3d.view_rotation
                region.tag_redraw()  # the 3D view's main region alone, as Blender's own orbit redraws
                while len(d.draws.get(key, ())) == n:
                    yield 0.0
                times.append(d.draws[key][-1])
            g = [1000.0 * (b - a) for a, b in zip(times, times[1:])]
            gaps[label] += g
            rounds[label].append(_summary(g)["median_ms"])
            for name, v in spans.items():
                toolkit[label].setdefault(name, []).extend(v)
            for k, v in d.state.stats.items():
                if v - stats0.get(k, 0):
                    frames[label][k] = frames[label].get(k, 0) + v - stats0.get(k, 0)
            own = _median(spans.get("PRE_VIEW handler", []) + spans.get("draw_view", []))
            d.log(f"round {r + 1} {label}: median {rounds[label][-1]:.0f} ms (the toolkit's handlers {own:.1f} ms)")
    results = {}
    for label in gaps:
        results[label] = {**_summary(gaps[label]), "round_medians_ms": rounds[label]}
        if toolkit[label]:
            results[label]["toolkit_ms"] = {name: _median(v) for name, v in toolkit[label].items()}
            results[label]["frames"] = frames[label]
    d.record("orbit", results)
    d.record("region", [region.width, region.height])
    d.record("blender", bpy.app.version_string)
    d.record("overlay_stats", dict(d.state.stats))
