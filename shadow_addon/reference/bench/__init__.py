"""Benchmark suite behind ``scripts/bench.py``: techniques vs the bare render, peers, mesh prep, memory.

Every speed figure is a median over several frames after a warm-up, each frame's
passes timed after a GPU sync (``Frame.timings``), and reported as a ratio to a
baseline measured in the same run (these machines are noisy).  Fidelity figures use
the same definitions as the technique tests (``reference.metrics``).

By what it measures: :mod:`.plan` (what a run measures, shared timing loop and script options),
:mod:`.frames` (frame times, mesh preparation, memory, targets, scaling), :mod:`.peers` (Blender's engines),
:mod:`.fidelity` (the oracle's references), :mod:`.report` (Markdown and the printed tables); :func:`run` runs
them in order.
"""

from __future__ import annotations

import time

from ...render import registry as technique_registry
from .frames import measure_frames, measure_memory, measure_prep, measure_target_frames, scaling, target_checks
from .peers import measure_peers, measure_target_peers
from .plan import (
    ASSETS,
    PEER_LIGHTS,
    ROOT,
    TARGET_SIZE,
    TEST_MESHES,
    Plan,
    finish_script,
    interleaved_timings,
    machine,
    mesh_for,
    script_parser,
    script_renderer,
    technique_sets,
)
from .report import (
    SPEED_BEGIN,
    SPEED_END,
    markdown,
    scale_markdown,
    scale_short,
    short_table,
    speed_table,
    sweep_markdown,
    with_speed_table,
)
from .scale import measure_scale

__all__ = [
    "ASSETS",
    "ROOT",
    "SPEED_BEGIN",
    "SPEED_END",
    "TEST_MESHES",
    "Plan",
    "finish_script",
    "interleaved_timings",
    "machine",
    "markdown",
    "measure_scale",
    "mesh_for",
    "run",
    "scale_markdown",
    "scale_short",
    "script_parser",
    "script_renderer",
    "short_table",
    "speed_table",
    "sweep_markdown",
    "with_speed_table",
]


def run(
    quick: bool, log=print, peers: bool = True, checkpoint=None, sweep=None, progress=None, scale: bool = False
) -> dict:
    """Measure everything; ``checkpoint(results)`` is called after each section (partial results survive).

    ``sweep`` is a callable ``sweep(log) -> dict`` (``shadow_addon.sweep.bench.measure``, one layer
    up: the caller passes it) that adds the sweep throughput section; None leaves it out.  ``scale`` adds the
    scale section (:mod:`.scale`: F12 through the installed add-on on thousands of objects, instances and
    millions of triangles, in child Blender processes; tiny counts when ``quick``).  ``progress``
    (an :class:`~shadow_addon.output.progress.Progress`) is told the number of sections and each one as it starts."""
    from ...render.renderer import Renderer
    from .. import peers as _peers  # noqa: F401  (import everything now: a long run must not mix code versions)

    checkpoint = checkpoint or (lambda results: None)
    names = ["frames", "targets", "mesh prep", "memory"] + ["peers", "target peers"] * peers
    names += ["scale"] * scale + ["sweep"] * bool(sweep)
    if progress is not None:
        progress.set_total(len(names))

    def section(name: str, title: str) -> None:
        if progress is not None:
            progress.step(name)
        log(title)

    plan = Plan(quick)
    start = time.perf_counter()
    with Renderer() as renderer:
        results = {"quick": quick, "machine": machine(), "date": time.strftime("%Y-%m-%d %H:%M:%S %Z")}
        results["techniques"] = [technique_registry.technique_label(t) for t in technique_sets()]
        section("frames", "frames (median ms, ratio to the bare lit render)")
        results["frames"] = measure_frames(renderer, plan, log)
        checkpoint(results)
        section("targets", "targets: the bunny at 1280x720, sphere-1M with 8 lights")
        results["target_frames"] = measure_target_frames(renderer, plan, log)
        checkpoint(results)
        section("mesh prep", "mesh preparation")
        results["mesh_prep"] = measure_prep(renderer, plan, log)
        section("memory", "memory")
        results["memory"] = measure_memory(renderer, log)
        checkpoint(results)
        if peers:
            section("peers", "peers (Blender's engines)")
            results["peers"] = measure_peers(renderer, plan, log)
            checkpoint(results)
            w, h = TARGET_SIZE
            section("target peers", f"peers on the bunny, {PEER_LIGHTS} point lights, {w}x{h}")
            results["target_peers"] = measure_target_peers(renderer, plan, log)
            checkpoint(results)
        results["targets"] = target_checks(results["target_frames"], results.get("target_peers"))
        results["scaling"] = scaling(results["frames"])
    if scale:
        section("scale", "scale: F12 through the engine against Workbench and EEVEE (issue 23)")
        results["scale"] = measure_scale(quick, log=log)
        checkpoint(results)
    if sweep is not None:
        section("sweep", "sweep throughput (items per second)")
        results["sweep"] = sweep(log)
    results["duration_s"] = time.perf_counter() - start
    return results
