"""What a benchmark run measures and the pieces every bench script shares: the plan, the meshes, the technique
configurations, the interleaved timing loop, the scripts' options and the machine's description."""

from __future__ import annotations

import os
import platform
import statistics
import time
from contextlib import contextmanager

import numpy as np

from ...core.mesh import load_obj
from ...core.scene import default_rig, scene_from_mesh
from ...core.synthetic import sphere_for
from ...render import registry as technique_registry

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


ASSETS = os.path.join(ROOT, "assets")  # the test meshes ship with the repository
TEST_MESHES = (
    "spot.obj",
    "fandisk.obj",
    "rocker-arm.obj",
    "stanford-bunny.obj",
    "teapot.obj",
    "suzanne.obj",
    "dodecahedron.obj",
)
"""The seven meshes of ``assets/`` that fidelity figures are quoted over ("on every test mesh"): the test suite
and the bench scripts read this one list."""


class Plan:
    """What one run measures; ``quick`` fits a CI smoke run (a few minutes; the targets with fewer frames)."""

    def __init__(self, quick: bool):
        self.quick = quick
        self.scenes = ["dodecahedron", "stanford-bunny"] if quick else ["dodecahedron", "stanford-bunny", "sphere-1M"]
        self.lights = [1, 4] if quick else [1, 4, 8]
        self.sizes = [(640, 360)] if quick else [(640, 360), (1280, 720), (1920, 1080)]
        self.frames = 3 if quick else 5
        self.warmup = 1
        self.prep_sizes = [10_000, 100_000] if quick else [10_000, 100_000, 1_000_000]
        self.peer_size = (320, 180) if quick else (640, 360)
        self.peer_samples = 4 if quick else 16
        self.peer_engines = ["workbench", "cycles", "eevee"]
        # issue 15's targets: the bunny at 1280x720 in both modes (fewer frames when quick)
        self.target_lights = [1, 4, 8]
        self.target_frames = 3 if quick else 7
        self.target_warmup = 2  # the targets start right after another scene: two untimed frames settle it
        self.target_peer_frames = 1 if quick else 3


def mesh_for(name: str):
    if name == "sphere-1M":
        return sphere_for(1_000_000), np.eye(4)
    return load_obj(os.path.join(ASSETS, name + ".obj"))


def technique_sets() -> list[tuple[str, ...]]:
    return [()] + technique_registry.expand_all()


TIMED_SETTINGS = {"shadow-map": {"reuse_depth": False}}
"""Benchmarked frames render every pass: shadow maps would otherwise skip their depth passes
on a scene that does not move (the viewport's idle case, timed by bench_shadow_map.py)."""


def timed_configs(sets) -> list[tuple]:
    """``(names, settings)`` per technique set, with :data:`TIMED_SETTINGS` applied."""
    return [(names, {n: TIMED_SETTINGS[n] for n in names if n in TIMED_SETTINGS}) for names in sets]


TARGET_SCENE = "stanford-bunny"


TARGET_SIZE = (1280, 720)


PEER_LIGHTS = 4
"""The targets' scene: the bunny (69k triangles) at 1280x720; Blender's engines with 4 point lights."""


HORIZON = "ssao (horizon)"
"""The label of SSAO's horizon mode (default settings otherwise) among the target configurations."""


def target_configs() -> tuple[list[tuple], list[str]]:
    """Every technique and combination (as ``_configs``), then SSAO's horizon mode; and their labels."""
    sets = technique_sets()
    configs = timed_configs(sets) + [(("ssao",), {"ssao": {"mode": "horizon"}})]
    return configs, [technique_registry.technique_label(n) for n in sets] + [HORIZON]


def target_scene(mesh, axes, n_lights: int, rig: str):
    scene = scene_from_mesh(mesh, axes, n_lights=n_lights)
    if rig != "spot":
        scene.lights = default_rig(n_lights, scene.center, scene.radius, type=rig)
    return scene


def script_parser(prog: str, doc: str, frames: int, warmup: int, fidelity: bool = False):
    """The options every ``scripts/bench_<technique>.py`` shares (``--quick``, ``--frames``, ...); ``fidelity``:
    also ``--no-speed`` and ``--no-fidelity``, for a script that times frames and compares with the oracle."""
    import argparse

    p = argparse.ArgumentParser(prog=prog, description=doc.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="a small plan (smoke run)")
    p.add_argument(
        "--frames",
        type=int,
        default=frames,
        help=f"timed frames per configuration, their median reported (default {frames})",
    )
    p.add_argument(
        "--warmup", type=int, default=warmup, help=f"untimed frames before each configuration (default {warmup})"
    )
    p.add_argument("--json", default=None, help="write all figures to this JSON file (default: none, tables only)")
    if fidelity:
        p.add_argument("--no-speed", action="store_true", help="skip the timed frames (fidelity only)")
        p.add_argument(
            "--no-fidelity", action="store_true", help="skip the comparison with the ray-cast oracle (speed only)"
        )
    return p


@contextmanager
def script_renderer(technique: str | None = None):
    """A bench script's renderer and the figures' dict it fills in: ``(renderer, results)``, the dict holding the
    technique (where the script has one), Python's version, the machine and the GPU (also printed)."""
    from ...render.renderer import Renderer

    results = {} if technique is None else {"technique": technique}
    results |= {"python": platform.python_version(), "machine": platform.machine()}
    with Renderer() as renderer:
        results["renderer"] = renderer.renderer_string
        print(f"GPU: {renderer.renderer_string}")
        yield renderer, results


def finish_script(results: dict, start: float, json_path: str | None) -> int:
    """Record the duration, write the JSON if asked (atomically) and say so."""
    from ...output import files

    results["duration_s"] = time.perf_counter() - start
    if json_path:
        files.write_json(json_path, results)
        print(f"wrote {json_path}")
    print(f"done in {results['duration_s']:.0f} s")
    return 0


def interleaved_timings(renderer, scene, view, configs, frames: int, warmup: int) -> list[dict]:
    """Median timing sections (ms) of each ``(technique, settings)`` in ``configs``.

    Frames of the configurations alternate (a, b, c, a, b, c, ...) so that load from other
    processes on a shared machine weighs on every configuration, the baseline included, alike.
    """
    runs = [[] for _ in configs]
    for i in range(warmup + frames):
        for j, (technique, settings) in enumerate(configs):
            frame = renderer.render(scene, view, technique, settings, read_color=False)
            if i >= warmup:
                runs[j].append(frame.timings)
    return [{k: statistics.median(t.get(k, 0.0) for t in r) for k in sorted(set().union(*r))} for r in runs]


def machine() -> dict:
    import bpy
    import gpu

    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "blender_version": bpy.app.version_string,
        "gpu_renderer": gpu.platform.renderer_get(),
        "gpu_vendor": gpu.platform.vendor_get(),
        "gpu_backend": gpu.platform.backend_type_get(),
    }
