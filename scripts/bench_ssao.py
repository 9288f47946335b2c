"""Benchmark of SSAO: per-pass frame times against a bare lit render, and the half-resolution error cost.

    .venv/bin/python scripts/bench_ssao.py [--quick] [--frames N] [--json PATH] [--no-fidelity] [--no-speed]

Speed: the Stanford bunny (69k triangles, default three-light rig) at 1280x720 and
1920x1080; hemisphere mode with 16, 32 and 64 samples, horizon mode with 16, 32 and 64
depth taps, both with the bilateral blur, the original's box blur at 64, and half
resolution for hemisphere 64 and horizon 16.  Each configuration is warmed up, then the
median of several frames (interleaved with the baseline's, so a shared machine's load
weighs on all alike) is taken of every GPU-synced section of ``Frame.timings``: the AO pass
(``ssao``), the blur (``ssao_blur``), the upsampling (``ssao_upsample``, half resolution
only) and the whole frame.  Ratios are to technique ``none`` (the bare lit render: G-buffer
and composite) measured in the same run on the same scene and size.

Fidelity: at 640x480, full against half resolution, for both modes, on three meshes:
mean absolute error and correlation of ``ao`` against the ray-traced oracle (256 rays, a
seeded subset of 2000 surface pixels, the same radius), i.e. what half resolution costs.
"""

from __future__ import annotations

import os
import platform
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from shadow_addon.reference.bench import finish_script, interleaved_timings, script_parser  # noqa: E402

ASSETS = os.path.join(ROOT, "assets")  # the test meshes ship with the repository

RADIUS = 0.5
SPEED_CONFIGS = {
    "hemisphere 16": {"mode": "hemisphere", "samples": 16},
    "hemisphere 32": {"mode": "hemisphere", "samples": 32},
    "hemisphere 64": {"mode": "hemisphere", "samples": 64},
    "hemisphere 64 box": {"mode": "hemisphere", "samples": 64, "blur": "box"},
    "hemisphere 64 half": {"mode": "hemisphere", "samples": 64, "half_res": True},
    "horizon 16": {"mode": "horizon", "samples": 16},
    "horizon 32": {"mode": "horizon", "samples": 32},
    "horizon 64": {"mode": "horizon", "samples": 64},
    "horizon 16 half": {"mode": "horizon", "samples": 16, "half_res": True},
}
QUICK_CONFIGS = ("hemisphere 16", "hemisphere 64", "hemisphere 64 half", "horizon 16", "horizon 16 half")
PASSES = ("ssao", "ssao_blur", "ssao_upsample")


def load(name: str):
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.core.scene import scene_from_mesh

    mesh, axes = load_obj(os.path.join(ASSETS, name))
    return scene_from_mesh(mesh, axes)


def speed(renderer, sizes, names, frames, warmup):
    scene = load("stanford-bunny.obj")
    rows = []
    for width, height in sizes:
        view = scene.camera.view(width, height)
        configs = [("none", {})] + [("ssao", {"ssao": {"radius": RADIUS, **SPEED_CONFIGS[n]}}) for n in names]
        base, *timed = interleaved_timings(renderer, scene, view, configs, frames, warmup)
        print(f"  {width}x{height}: none {base['total']:.1f} ms (gbuffer + composite)", flush=True)
        for name, t in zip(names, timed):
            row = {
                "size": [width, height],
                "config": name,
                "settings": SPEED_CONFIGS[name],
                "none_ms": base["total"],
                "total_ms": t["total"],
                "ratio": t["total"] / base["total"],
            }
            for p in PASSES:
                row[f"{p}_ms"] = t.get(p, 0.0)
                row[f"{p}_ratio"] = t.get(p, 0.0) / base["total"]
            rows.append(row)
            print(
                f"    {name:20s} ssao {row['ssao_ms']:7.1f} ms (x{row['ssao_ratio']:.2f}) | blur "
                f"{row['ssao_blur_ms']:6.1f} ms | upsample {row['ssao_upsample_ms']:5.1f} ms | frame "
                f"{row['total_ms']:7.1f} ms x{row['ratio']:.2f}",
                flush=True,
            )
    return rows


def fidelity(renderer, meshes, width, height):
    from shadow_addon.reference.metrics import continuous_metrics
    from shadow_addon.reference.oracle import Oracle

    rows = []
    for name in meshes:
        scene = load(name)
        view = scene.camera.view(width, height)
        frame = renderer.render(scene, view, "ssao", settings={"ssao": {"radius": RADIUS}}, passes=True)
        pos, nor = frame.passes["position"], frame.passes["normal"]
        surface = np.all(np.isfinite(pos), axis=-1)
        rng = np.random.default_rng(5)
        rows_, cols = np.nonzero(surface)
        pick = rng.choice(len(rows_), min(2000, len(rows_)), replace=False)
        pixels = np.stack([rows_[pick], cols[pick]], 1)
        ref = Oracle(scene).ambient_occlusion(pos, nor, radius=RADIUS, rays=256, pixels=pixels, seed=3)
        for mode, samples in (("hemisphere", 64), ("horizon", 16)):
            row = {"mesh": name, "mode": mode, "samples": samples}
            for half in (False, True):
                s = {"ssao": {"radius": RADIUS, "mode": mode, "samples": samples, "half_res": half}}
                f = renderer.render(scene, view, "ssao", settings=s, passes=True)
                m = continuous_metrics(f.passes["ao"], ref)
                key = "half" if half else "full"
                row[f"{key}_mae"], row[f"{key}_correlation"] = m["mae"], m["correlation"]
            rows.append(row)
            print(
                f"  {name:18s} {mode:10s} {samples:2d}: MAE full {row['full_mae']:.4f} half {row['half_mae']:.4f} "
                f"| correlation full {row['full_correlation']:.3f} half {row['half_correlation']:.3f}",
                flush=True,
            )
    return rows


def main(argv=None) -> int:
    p = script_parser("bench_ssao.py", __doc__, frames=3, warmup=1)
    p.add_argument("--no-speed", action="store_true")
    p.add_argument("--no-fidelity", action="store_true")
    args = p.parse_args(argv)

    from shadow_addon.render.renderer import Renderer

    start = time.perf_counter()
    results = {"technique": "ssao", "python": platform.python_version(), "machine": platform.machine()}
    with Renderer() as renderer:
        results["renderer"] = renderer.renderer_string
        print(f"GPU: {renderer.renderer_string}")
        if not args.no_speed:
            print("speed (bunny, three lights, radius 0.5, bilateral blur unless named):")
            sizes = ((640, 360),) if args.quick else ((1280, 720), (1920, 1080))
            names = QUICK_CONFIGS if args.quick else tuple(SPEED_CONFIGS)
            frames = min(args.frames, 2) if args.quick else args.frames
            results["speed"] = speed(renderer, sizes, names, frames, args.warmup)
        if not args.no_fidelity:
            print("half-resolution error cost (640x480, vs the ray-traced oracle):")
            meshes = ("spot.obj",) if args.quick else ("spot.obj", "stanford-bunny.obj", "suzanne.obj")
            results["fidelity"] = fidelity(renderer, meshes, 640, 480)
    return finish_script(results, start, args.json)


if __name__ == "__main__":
    sys.exit(main())
