"""Benchmark of SSAO: per-pass frame times against a bare lit render, and what each fast option costs in fidelity.

    .venv/bin/python scripts/bench_ssao.py [--quick] [--frames N] [--json PATH] [--no-fidelity] [--no-speed]

Speed: the Stanford bunny (69k triangles) under the default rig of 1 and 4 lights at
1280x720, and of 1 light at 1920x1080; each mode at its defaults (half resolution,
bilateral blur; horizon mode interleaved), and one option changed at a time: the blurs
(box, bilateral-2d), interleaving on or off, full resolution, fewer samples.  Each
configuration is warmed up, then the median of several frames (interleaved with the
baseline's, so a shared machine's load weighs on all alike) is taken of every GPU-synced
section of ``Frame.timings``: the AO pass (``ssao``), the blur (``ssao_blur``, both 1-D
passes), the upsampling (``ssao_upsample``, half resolution only) and the whole frame.
Ratios are to technique ``none`` (the bare lit render: G-buffer and composite) measured in
the same run on the same scene, lights and size.

Fidelity: at 640x480 on three meshes (all seven with ``--all-meshes``), the defaults of both
modes against full resolution and against interleaving on / off: mean absolute error and
correlation of ``ao`` against the ray-traced oracle (256 rays, a seeded subset of 2000 surface
pixels, the same radius).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from shadow_addon.reference.bench import TEST_MESHES as ALL_MESHES  # noqa: E402
from shadow_addon.reference.bench import finish_script, interleaved_timings, script_parser, script_renderer  # noqa: E402

ASSETS = os.path.join(ROOT, "assets")  # the test meshes ship with the repository

RADIUS = 0.5
SPEED_CONFIGS = {
    "hemisphere 64 (default)": {},
    "hemisphere 64 interleaved": {"interleave": "on"},
    "hemisphere 64 box": {"blur": "box"},
    "hemisphere 64 bilateral-2d": {"blur": "bilateral-2d"},
    "hemisphere 64 full res": {"half_res": False},
    "hemisphere 16": {"samples": 16},
    "horizon 64 (default)": {"mode": "horizon"},
    "horizon 64 not interleaved": {"mode": "horizon", "interleave": "off"},
    "horizon 16": {"mode": "horizon", "samples": 16},
    "horizon 64 full res": {"mode": "horizon", "half_res": False},
    "horizon 64 full res not interleaved": {"mode": "horizon", "half_res": False, "interleave": "off"},
}
QUICK_CONFIGS = ("hemisphere 64 (default)", "hemisphere 64 full res", "horizon 64 (default)")
PASSES = ("ssao", "ssao_blur", "ssao_upsample")
FIDELITY_CONFIGS = {
    "hemisphere default": {},
    "hemisphere full res": {"half_res": False},
    "hemisphere interleaved": {"interleave": "on"},
    "horizon default": {"mode": "horizon"},
    "horizon not interleaved": {"mode": "horizon", "interleave": "off"},
    "horizon full res, not interleaved": {"mode": "horizon", "half_res": False, "interleave": "off"},
}
MESHES = ("spot.obj", "stanford-bunny.obj", "suzanne.obj")


def load(name: str, n_lights: int = 3):
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.core.scene import scene_from_mesh

    mesh, axes = load_obj(os.path.join(ASSETS, name))
    return scene_from_mesh(mesh, axes, n_lights=n_lights)


def speed(renderer, plan, names, frames, warmup):
    rows = []
    for (width, height), n_lights in plan:
        scene = load("stanford-bunny.obj", n_lights)
        view = scene.camera.view(width, height)
        configs = [("none", {})] + [("ssao", {"ssao": {"radius": RADIUS, **SPEED_CONFIGS[n]}}) for n in names]
        base, *timed = interleaved_timings(renderer, scene, view, configs, frames, warmup)
        print(f"  {width}x{height}, {n_lights} light(s): none {base['total']:.1f} ms (gbuffer + composite)", flush=True)
        for name, t in zip(names, timed):
            row = {
                "size": [width, height],
                "lights": n_lights,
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
                f"    {name:36s} ssao {row['ssao_ms']:7.1f} ms (x{row['ssao_ratio']:.2f}) | blur "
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
        row = {"mesh": name}
        for label, settings in FIDELITY_CONFIGS.items():
            f = renderer.render(scene, view, "ssao", settings={"ssao": {"radius": RADIUS, **settings}}, passes=True)
            m = continuous_metrics(f.passes["ao"], ref)
            row[label] = {"mae": m["mae"], "correlation": m["correlation"]}
        rows.append(row)
        cells = " | ".join(f"{k} {v['correlation']:.3f} / {v['mae']:.4f}" for k, v in row.items() if k != "mesh")
        print(f"  {name:18s} {cells}", flush=True)
    return rows


def main(argv=None) -> int:
    p = script_parser("bench_ssao.py", __doc__, frames=5, warmup=1, fidelity=True)
    p.add_argument("--all-meshes", action="store_true", help="fidelity on every test mesh")
    args = p.parse_args(argv)

    start = time.perf_counter()
    with script_renderer("ssao") as (renderer, results):
        if not args.no_speed:
            print("speed (bunny, default rig, radius 0.5, defaults unless named):")
            plan = [((640, 360), 1)] if args.quick else [((1280, 720), 1), ((1280, 720), 4), ((1920, 1080), 1)]
            names = QUICK_CONFIGS if args.quick else tuple(SPEED_CONFIGS)
            frames = min(args.frames, 2) if args.quick else args.frames
            results["speed"] = speed(renderer, plan, names, frames, args.warmup)
        if not args.no_fidelity:
            print("fidelity (640x480, vs the ray-traced oracle): correlation / MAE")
            meshes = ("spot.obj",) if args.quick else (ALL_MESHES if args.all_meshes else MESHES)
            results["fidelity"] = fidelity(renderer, meshes, 640, 480)
    return finish_script(results, start, args.json)


if __name__ == "__main__":
    sys.exit(main())
