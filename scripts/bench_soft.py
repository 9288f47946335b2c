"""Benchmark of soft shadows: penumbra error against ray-traced penumbrae, and the cost per light.

    .venv/bin/python scripts/bench_soft.py [--quick] [--json PATH] [--no-eevee] [--no-speed]

Fidelity: test meshes under one light with a size (spot, point, sun, area), 320x240, against
``Oracle.soft_visibility`` (64 rays per pixel to the light's shape, on every pixel of the band
around the hard shadow's edge and on every second pixel elsewhere).  Methods: PCSS (2048 maps),
soft shadow volumes with 16 samples, hard shadow volumes (what no penumbra scores) and EEVEE's
soft shadows through the peer pairing (the same Blender scene; EEVEE's light radius, its
default shadow resolution, ``--eevee-samples`` render samples: shadowed / unshadowed frame).
Figures: MAE over every scored pixel, MAE inside the reference's penumbra, penumbra width ratio.

Speed: the bunny at 1280x720 with 1 and 4 spot lights of radius 0.15: milliseconds per light of
hard PCF and PCSS shadow maps, hard and 16-sample shadow volumes, as ratios to the bare lit render
measured interleaved in the same run.
"""

from __future__ import annotations

import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

from shadow_addon.reference.bench import finish_script, interleaved_timings, script_parser, script_renderer  # noqa: E402

ASSETS = os.path.normpath(os.path.join(ROOT, "..", "shared", "assets"))
if not os.path.isdir(ASSETS):
    ASSETS = os.path.join(ROOT, "assets")

CASES = [
    ("spot", "spot:elev=55:azim=20:radius=0.15"),
    ("stanford-bunny", "point:elev=40:azim=-30:radius=0.2"),
    ("fandisk", "sun:elev=45:azim=60:radius=0.05"),
    ("spot", "area:elev=60:azim=120:size=0.4"),
    ("teapot", "spot:elev=50:azim=200:radius=0.3"),
    ("rocker-arm", "point:elev=50:azim=100:radius=0.1"),
]
METHODS = {
    "pcss": ("shadow-map", {"shadow-map": {"filter": "pcss"}}),
    "volumes x16": ("shadow-volume", {"shadow-volume": {"samples": 16}}),
    "hard volumes": ("shadow-volume", {}),
}


def _scene(mesh_name: str, spec: str):
    from shadow_addon.cli import parse_light
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.core.scene import scene_from_mesh

    mesh, axes = load_obj(os.path.join(ASSETS, f"{mesh_name}.obj"))
    scene = scene_from_mesh(mesh, axes, n_lights=0)
    scene.lights = [parse_light(spec, scene.center, scene.radius)]
    return scene


def fidelity(renderer, cases, width, height, eevee: bool, eevee_samples: int):
    from shadow_addon.core.scene import light_mask
    from shadow_addon.reference.compare import soft_pixels
    from shadow_addon.reference.metrics import soft_shadow_metrics
    from shadow_addon.reference.oracle import Oracle

    rows = []
    for mesh_name, spec in cases:
        scene = _scene(mesh_name, spec)
        view = scene.camera.view(width, height)
        light = scene.lights[0]
        base = renderer.render(scene, view, passes=True)
        pos, nor = base.passes["position"], base.passes["normal"]
        mask = light_mask(light, pos, nor)
        oracle = Oracle(scene)
        hard = oracle.shadow_visibility(pos, nor, light, mask=mask)
        start = time.perf_counter()
        ref = oracle.soft_visibility(pos, nor, light, rays=64, pixels=soft_pixels(hard, mask), mask=mask)
        row = {"mesh": mesh_name, "light": spec, "reference_s": time.perf_counter() - start, "methods": {}}
        for name, (tech, settings) in METHODS.items():
            vis = renderer.render(scene, view, tech, settings, passes=True).passes["visibility"][0]
            row["methods"][name] = soft_shadow_metrics(vis, ref, mask)
        if eevee:
            from shadow_addon.reference.peers import PeerScene

            with PeerScene(scene, width, height) as peer:
                peer.bl.eevee.shadow_ray_count = 4 if hasattr(peer.bl.eevee, "shadow_ray_count") else 1
                vis = peer.visibility("eevee", 0, eevee_samples)
            row["methods"]["eevee"] = soft_shadow_metrics(np.where(mask, vis, np.nan), ref, mask)
        rows.append(row)
        cells = "  ".join(
            f"{n}: {m['penumbra_mae']:.3f} ({m['mae']:.4f})" for n, m in row["methods"].items() if m["pixels"]
        )
        print(f"  {mesh_name:15s} {spec.split(':')[0]:5s} penumbra MAE (overall):  {cells}", flush=True)
    return rows


def speed(renderer, light_counts, frames, warmup, width, height):
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.core.scene import default_rig, scene_from_mesh

    mesh, axes = load_obj(os.path.join(ASSETS, "stanford-bunny.obj"))
    rows = []
    for n in light_counts:
        scene = scene_from_mesh(mesh, axes, n_lights=n)
        scene.lights = default_rig(n, scene.center, scene.radius)
        for light in scene.lights:
            light.radius = 0.15 * scene.radius
        view = scene.camera.view(width, height)
        configs = [
            ("none", {}),
            ("shadow-map", {"shadow-map": {"reuse_depth": False}}),
            ("shadow-map", {"shadow-map": {"filter": "pcss", "reuse_depth": False}}),
            ("shadow-volume", {}),
            ("shadow-volume", {"shadow-volume": {"samples": 16}}),
        ]
        t = interleaved_timings(renderer, scene, view, configs, frames, warmup)
        base = t[0]["total"]
        names = ["pcf", "pcss", "volumes hard", "volumes x16"]
        row = {"lights": n, "none_ms": base}
        for name, timing in zip(names, t[1:]):
            row[name] = {"ms_per_light": (timing["total"] - base) / n, "ratio": timing["total"] / base}
        rows.append(row)
        cells = "  ".join(f"{k} {row[k]['ms_per_light']:.0f} ms/light (x{row[k]['ratio']:.2f})" for k in names)
        print(f"  {n} lights: none {base:.0f} ms | {cells}", flush=True)
    return rows


def main(argv=None) -> int:
    p = script_parser("bench_soft.py", __doc__, frames=3, warmup=1)
    p.add_argument("--no-eevee", action="store_true", help="skip EEVEE (its first frame compiles shaders: minutes)")
    p.add_argument("--no-speed", action="store_true", help="skip the timed frames (penumbra errors only)")
    p.add_argument("--eevee-samples", type=int, default=16, help="EEVEE render samples (default 16)")
    args = p.parse_args(argv)

    start = time.perf_counter()
    with script_renderer() as (renderer, results):
        print("fidelity (320x240, vs 64 rays per pixel to the light's shape):")
        cases = CASES[:2] if args.quick else CASES
        results["eevee"] = None if args.no_eevee else {"samples": args.eevee_samples, "shadow_resolution": "default"}
        results["fidelity"] = fidelity(renderer, cases, 320, 240, not args.no_eevee, args.eevee_samples)
        if not args.no_speed:
            print("speed (bunny, 1280x720, spot rig of radius 0.15):")
            counts = (1,) if args.quick else (1, 4)
            results["speed"] = speed(renderer, counts, args.frames, args.warmup, 1280, 720)
    return finish_script(results, start, args.json)


if __name__ == "__main__":
    sys.exit(main())
