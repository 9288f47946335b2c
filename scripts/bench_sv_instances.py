"""Shadow volumes of one instanced object: the per-instance path (every instance one caster) against the
instanced one (all instances planned at once), interleaved in one process, medians.

    .venv/bin/python scripts/bench_sv_instances.py N [REPS]

N instances of ``core.synthetic.sphere_for(2000)`` on a 36 m grid over a 40 m floor, a sun and a spot,
640x360, ``Renderer.render`` with shadow-volume.  Per repetition and variant (each its own warm renderer):
``light-moved`` (the lights turned a little: every volume planned anew), then ``camera-only`` (the camera
turned: light-space volumes reused); the whole render and the shadow-volume pass alone (its timer section,
synced).  The first repetition is a warm-up.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import bpy  # noqa: E402, F401  (Blender first)
import numpy as np  # noqa: E402

from shadow_addon.core import synthetic  # noqa: E402
from shadow_addon.core.instances import expand_instances  # noqa: E402
from shadow_addon.core.scene import (  # noqa: E402
    Scene,
    SceneObject,
    camera_from_placement,
    floor_mesh,
    light_from_placement,
)
from shadow_addon.passes.shadow_volume import technique as svt  # noqa: E402
from shadow_addon.render.renderer import Renderer  # noqa: E402

W, H, T = 640, 360, "shadow-volume"
CENTER, RADIUS = np.zeros(3), 20.0


def scene_of(n: int) -> Scene:
    mesh = synthetic.sphere_for(2000)
    xs = np.linspace(-18.0, 18.0, int(np.ceil(np.sqrt(n))))
    mats = []
    for x in xs:
        for y in xs:
            m = np.diag([0.25, 0.25, 0.25, 1.0])
            m[:3, 3] = (x, y, 0.25)
            mats.append(m)
    mats = np.array(mats[:n])
    objs = [
        SceneObject(mesh, mats[0], instances=mats, color=(0.7, 0.6, 0.5), name="spheres"),
        SceneObject(floor_mesh(40.0), np.eye(4), checker=1.0),
    ]
    return Scene(objects=objs, lights=lights(0.0), camera=camera(0.0), center=CENTER, radius=RADIUS)


def lights(turn: float) -> list:
    return [
        light_from_placement("sun", CENTER, RADIUS, elev=50, azim=30 + turn),
        light_from_placement("spot", CENTER, RADIUS, elev=60, azim=130 + turn),
    ]


def camera(turn: float):
    return camera_from_placement(CENTER, RADIUS, elev=35, azim=-60 + turn)


def timed(r, scene) -> tuple[float, dict, float]:
    """Seconds of the whole render, the technique's sidecar figures, seconds of the shadow-volume pass."""
    start = time.perf_counter()
    frame = r.render(scene, scene.camera.view(W, H), T)
    return time.perf_counter() - start, frame.info[T], frame.timings["shadow_volume"] / 1000.0


def main(n: int, reps: int) -> None:
    scene = scene_of(n)
    instanced = svt._frame_scene
    variants = {"per-instance": lambda s, silhouette: expand_instances(s), "instanced": instanced}
    renderers = {k: Renderer() for k in variants}
    modes = ("light-moved", "camera-only", "pass light-moved", "pass camera-only")
    times = {(k, mode): [] for k in variants for mode in modes}
    step = 0
    try:
        for rep in range(reps + 1):
            for k, frame_scene in variants.items():
                svt._frame_scene = frame_scene
                step += 1
                scene.lights, scene.camera = lights(0.5 * step), camera(0.0)
                a, info, pa = timed(renderers[k], scene)
                scene.camera = camera(3.0)
                b, _, pb = timed(renderers[k], scene)
                print(
                    f"{rep} {k}: light-moved {a:.2f} s (pass {pa:.2f} s), camera-only {b:.2f} s (pass {pb:.2f} s), "
                    f"silhouette_ms {info['silhouette_ms']}"
                )
                if rep:
                    for mode, t in zip(modes, (a, b, pa, pb)):
                        times[(k, mode)].append(t)
    finally:
        svt._frame_scene = instanced
        for r in renderers.values():
            r.free()
    for mode in modes:
        old, new = (statistics.median(times[(k, mode)]) for k in variants)
        print(f"{n} instances, {mode}: per-instance {old:.2f} s, instanced {new:.2f} s: {old / new:.2f}x")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("n", type=int, help="instances of the sphere (e.g. 2000 or 10000)")
    parser.add_argument("reps", type=int, nargs="?", default=3, help="repetitions, the first a warm-up (default 3)")
    args = parser.parse_args()
    main(args.n, args.reps)
