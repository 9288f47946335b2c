"""Benchmark of the shadow-map technique: frame times against a bare lit render, and fidelity.

    .venv/bin/python scripts/bench_shadow_map.py [--quick] [--json PATH] [--no-fidelity] [--no-speed]

Issue 15: the default settings (2048 maps redrawn every frame) with 1, 4 and 8 lights of the
default spot rig and of the same rig of point lights, against the bare render and against the
paths before issue 15 (``one_pass`` and ``depth_culling`` off), frames of the three interleaved.

Speed: the Stanford bunny at 1280x720 with 1, 4 and 8 lights (the default rig of spot
lights) and maps of 1024, 2048 and 4096 texels.  Each configuration is warmed up, then the
median of several frames (interleaved with the baseline's, so a shared machine's load
weighs on both alike) is taken of every GPU-synced section (``Frame.timings``): the
depth passes (``sm_depth``, re-rendered every frame here, as when lights or objects move)
and the visibility pass (``sm_visibility``) separately, and the whole frame.  Ratios are to
technique ``none`` (the bare lit render) measured in the same run on the same scene; the
``static`` column is a frame whose maps were reused (nothing moved), the viewport's idle case.

Fidelity: every mesh in ``assets/``, sun / spot / point lights at elevations 15, 45
and 75 degrees, 640x480, against the exact ray-cast oracle: the worst mismatch and interior
mismatch per mesh and light type, with default settings (2048^2) and with hard 4096^2 maps.
"""

from __future__ import annotations

import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from shadow_addon.reference.bench import finish_script, interleaved_timings, script_parser, script_renderer  # noqa: E402

ASSETS = os.path.join(ROOT, "assets")  # the test meshes ship with the repository

TECH = "shadow-map"


def speed(renderer, light_counts, sizes, frames, warmup, width, height):
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.core.scene import scene_from_mesh

    mesh, axes = load_obj(os.path.join(ASSETS, "stanford-bunny.obj"))
    rows = []
    for n in light_counts:
        scene = scene_from_mesh(mesh, axes, n_lights=n)
        view = scene.camera.view(width, height)
        for size in sizes:
            moving = {TECH: {"size": size, "reuse_depth": False, "resolution": "fixed"}}  # the size asked for
            static = {TECH: {"size": size, "resolution": "fixed"}}
            base, t, st = interleaved_timings(
                renderer, scene, view, [("none", {}), (TECH, moving), (TECH, static)], frames, warmup
            )
            info = renderer.render(scene, view, technique=TECH, settings=moving, read_color=False).info[TECH]
            row = {
                "lights": n,
                "size": size,
                "none_ms": base["total"],
                "depth_ms": t.get("sm_depth", 0.0),
                "visibility_ms": t.get("sm_visibility", 0.0),
                "total_ms": t["total"],
                "static_total_ms": st["total"],
                "ratio": t["total"] / base["total"],
                "static_ratio": st["total"] / base["total"],
                "depth_ratio": t.get("sm_depth", 0.0) / base["total"],
                "visibility_ratio": t.get("sm_visibility", 0.0) / base["total"],
                "layers": info["layers"],
                "depth_MiB": info["depth_bytes"] / 2**20,
            }
            rows.append(row)
            print(
                f"  {n} lights {size:5d}^2: none {base['total']:7.1f} ms | depth {row['depth_ms']:7.1f} ms "
                f"(x{row['depth_ratio']:.2f}) visibility {row['visibility_ms']:7.1f} ms "
                f"(x{row['visibility_ratio']:.2f}) | frame x{row['ratio']:.2f}, static x{row['static_ratio']:.2f}",
                flush=True,
            )
    return rows


BEFORE = {"one_pass": False, "depth_culling": False}
"""The paths before issue 15: one visibility draw per light with per-texel taps, every face in the depth pass."""


def targets(renderer, light_counts, frames, warmup, width, height):
    """Issue 15's figures: the default settings (PCF 5x5, 2048 maps, maps redrawn every frame) against
    the bare render and against the paths before it (:data:`BEFORE`), frames interleaved in one run,
    for the default rig of spot lights and the same rig of point lights."""
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.core.scene import default_rig, scene_from_mesh

    mesh, axes = load_obj(os.path.join(ASSETS, "stanford-bunny.obj"))
    rows = []
    for light_type in ("spot", "point"):
        for n in light_counts:
            scene = scene_from_mesh(mesh, axes, n_lights=n)
            if light_type != "spot":
                scene.lights = default_rig(n, scene.center, scene.radius, type=light_type)
            view = scene.camera.view(width, height)
            configs = [
                ("none", {}),
                (TECH, {TECH: dict(BEFORE, reuse_depth=False)}),
                (TECH, {TECH: {"reuse_depth": False}}),
            ]
            base, before, after = interleaved_timings(renderer, scene, view, configs, frames, warmup)
            row = {"light_type": light_type, "lights": n, "none_ms": base["total"], "target_ratio": 1.0 + 0.5 * n}
            for name, t in (("before", before), ("after", after)):
                depth = t.get("sm_depth", 0.0)
                row[name] = {
                    "total_ms": t["total"],
                    "ratio": t["total"] / base["total"],
                    "depth_ms": depth,
                    "visibility_ms": t.get("sm_visibility", 0.0),
                    "depth_ratio": depth / base["total"],
                    "visibility_ratio": t.get("sm_visibility", 0.0) / base["total"],
                }
            rows.append(row)
            b, a = row["before"], row["after"]
            print(
                f"  {light_type:5s} x{n}: none {base['total']:6.1f} ms | before x{b['ratio']:.2f}"
                f" (depth x{b['depth_ratio']:.2f} vis x{b['visibility_ratio']:.2f}) | after x{a['ratio']:.2f}"
                f" (depth x{a['depth_ratio']:.2f}"
                f" vis x{a['visibility_ratio']:.2f}) | target x{row['target_ratio']:.1f}",
                flush=True,
            )
    return rows


def fidelity(renderer, meshes, types, elevs, width, height):
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.core.scene import light_from_placement, light_mask, normalising_matrix, scene_from_mesh
    from shadow_addon.reference.metrics import shadow_metrics
    from shadow_addon.reference.oracle import Oracle

    configs = {
        "default": {},  # resolution 'screen': maps matched to the view (512 for these meshes at 640x480)
        "default 2048": {"resolution": "fixed"},  # the defaults before issue 15: every map 2048
        "hard 4096": {"filter": "hard", "size": 4096, "resolution": "fixed"},
    }
    rows = []
    for name in meshes:
        mesh, axes = load_obj(os.path.join(ASSETS, f"{name}.obj"))
        _, center, radius = normalising_matrix(mesh, axes)
        for light_type in types:
            worst = {c: {"mismatch": 0.0, "interior_mismatch": 0.0} for c in configs}
            for elev in elevs:
                light = light_from_placement(light_type, center, radius, elev=elev, azim=30.0 + elev, dist=4.0)
                scene = scene_from_mesh(mesh, axes, lights=[light])
                view = scene.camera.view(width, height)
                oracle = Oracle(scene)
                exact = mask = None
                for cname, settings in configs.items():
                    frame = renderer.render(scene, view, technique=TECH, settings={TECH: settings}, passes=True)
                    pos, nor = frame.passes["position"], frame.passes["normal"]
                    if exact is None:
                        mask = light_mask(light, pos, nor, 0.1)
                        exact = oracle.shadow_visibility(pos, nor, light, mask=mask)
                    m = shadow_metrics(frame.passes["visibility"][0], exact, mask)
                    for k in ("mismatch", "interior_mismatch"):
                        worst[cname][k] = max(worst[cname][k], m[k])
            row = {"mesh": name, "light": light_type, "elevations": list(elevs), "worst": worst}
            rows.append(row)
            d, f, h = worst["default"], worst["default 2048"], worst["hard 4096"]
            print(
                f"  {name:16s} {light_type:5s}: default mismatch {100 * d['mismatch']:.3f} % interior "
                f"{100 * d['interior_mismatch']:.3f} % | fixed 2048 mismatch {100 * f['mismatch']:.3f} % interior "
                f"{100 * f['interior_mismatch']:.3f} % | hard 4096 interior {100 * h['interior_mismatch']:.3f} %",
                flush=True,
            )
    return rows


def main(argv=None) -> int:
    p = script_parser("bench_shadow_map.py", __doc__, frames=5, warmup=2, fidelity=True)
    args = p.parse_args(argv)

    start = time.perf_counter()
    with script_renderer(TECH) as (renderer, results):
        if not args.no_speed:
            print("issue 15 (bunny, 1280x720, 2048 maps redrawn every frame; before = one_pass and depth_culling off):")
            frames = min(args.frames, 3) if args.quick else args.frames
            counts = (1, 4) if args.quick else (1, 4, 8)
            results["targets"] = targets(renderer, counts, frames, args.warmup, 1280, 720)
            print("speed (bunny, 1280x720, spot-light rig):")
            counts, sizes = ((1, 4), (1024, 2048)) if args.quick else ((1, 4, 8), (1024, 2048, 4096))
            frames = min(args.frames, 3) if args.quick else args.frames
            results["speed"] = speed(renderer, counts, sizes, frames, args.warmup, 1280, 720)
        if not args.no_fidelity:
            print("fidelity (640x480, worst over elevations, vs the ray-cast oracle):")
            if args.quick:
                meshes, elevs = ("dodecahedron", "fandisk", "stanford-bunny"), (15.0, 60.0)
            else:
                meshes = tuple(sorted(f[:-4] for f in os.listdir(ASSETS) if f.endswith(".obj")))
                elevs = (15.0, 45.0, 75.0)
            results["fidelity"] = fidelity(renderer, meshes, ("sun", "spot", "point"), elevs, 640, 480)
    return finish_script(results, start, args.json)


if __name__ == "__main__":
    sys.exit(main())
