"""Benchmark of the shadow-volume technique: adjacency build, frame time by method, per-frame CPU time.

    .venv/bin/python scripts/bench_shadow_volume.py [--quick] [--json PATH] [--frames N]

Adjacency: the numpy build (:func:`build_adjacency`, one sort of 64-bit edge keys) against
the same edge -> faces incidence through ``bmesh`` (:func:`build_adjacency_bmesh`), on
closed tori of about 10k, 100k and 1M triangles generated at run time (a regular grid,
welded by construction), and on the bunny.

Frame time at 1280x720: the Stanford bunny with 1, 4 and 8 lights of the default spot rig and
with 4 point lights, and sphere-1M (1,002,252 triangles) with 8 spot lights; each configuration
is warmed up, then the median of several GPU-synced frames (``Frame.timings``) is taken, the
frames of ``none`` (the bare lit render), ``method=silhouette`` and ``method=all-edges``
interleaved so a shared machine's load weighs on all alike.  Ratios are to ``none`` in the
same run.  Every frame finds its silhouettes anew (nothing light-dependent is cached).  Also
reported: volume quads and caps drawn per light, z-pass / z-fail per light, and the numpy
time of the silhouettes (``silhouette_ms``, all lights).

Per-frame CPU time, on the tori (10k -> 1M triangles), one light, 320x240:
``python_ms``  all-edges: the technique's own CPU work per frame (matrices, uniform blocks,
               state, binds) with the instanced draw call itself stubbed out;
``silhouette_ms`` silhouette: the numpy work per frame (signs, multiplicities, index arrays);
``submit_ms``  the whole ``run()`` without a GPU sync (what the caller waits for before it
               can go on); on llvmpipe vertex shading runs in the submitting thread;
``gpu_ms``     the GPU-synced section time, for scale.
"""

from __future__ import annotations

import os
import statistics
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from shadow_addon.passes.shadow_volume import METHODS  # noqa: E402
from shadow_addon.reference.bench import finish_script, interleaved_timings, script_parser, script_renderer  # noqa: E402

ASSETS = os.path.join(ROOT, "assets")  # the test meshes ship with the repository

TECH = "shadow-volume"


def torus(triangles: int):
    """A closed torus grid with about ``triangles`` triangles, as a welded TriMesh (numpy only)."""
    from shadow_addon.core.mesh import TriMesh

    n = max(3, int(round(np.sqrt(triangles / 2.0 * 3.0))))  # major segments
    m = max(3, int(round(triangles / 2.0 / n)))  # minor segments
    u, v = np.meshgrid(np.arange(n) * 2 * np.pi / n, np.arange(m) * 2 * np.pi / m, indexing="ij")
    big, small = 1.0, 0.35
    pos = np.stack(
        [(big + small * np.cos(v)) * np.cos(u), (big + small * np.cos(v)) * np.sin(u), small * np.sin(v)], axis=-1
    ).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a = i * m + j
    b = ((i + 1) % n) * m + j
    c = ((i + 1) % n) * m + (j + 1) % m
    d = i * m + (j + 1) % m
    tris = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return TriMesh(pos, tris.astype(np.int32), name=f"torus{len(tris)}")


def adjacency_rows(sizes, bmesh_limit):
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.passes.shadow_volume import build_adjacency, build_adjacency_bmesh

    meshes = [torus(t) for t in sizes]
    meshes.append(load_obj(os.path.join(ASSETS, "stanford-bunny.obj"))[0])
    rows = []
    for mesh in meshes:
        times = []
        for _ in range(3):
            adj = build_adjacency(mesh)
            times.append(adj.seconds)
        row = {
            "mesh": mesh.name,
            "triangles": int(len(mesh.triangles)),
            "records": int(adj.records),
            "numpy_s": min(times),
            "open_edges": adj.open_edges,
            "nonmanifold_edges": adj.nonmanifold_edges,
        }
        if len(mesh.triangles) <= bmesh_limit:
            pairs, counts, seconds = build_adjacency_bmesh(mesh)
            row["bmesh_s"] = seconds
            row["bmesh_agrees"] = bool(len(pairs) == adj.edges)
        rows.append(row)
        bm = f"bmesh {row['bmesh_s']:7.3f} s (x{row['bmesh_s'] / row['numpy_s']:.0f})" if "bmesh_s" in row else ""
        print(f"  {row['mesh']:16s} {row['triangles']:8d} tris: numpy {row['numpy_s']:7.3f} s  {bm}", flush=True)
    return rows, meshes


FRAME_CASES = [
    ("stanford-bunny", 1, "spot"),
    ("stanford-bunny", 4, "spot"),
    ("stanford-bunny", 8, "spot"),
    ("stanford-bunny", 4, "point"),
    ("sphere-1M", 8, "spot"),
]
QUICK_CASES = [("stanford-bunny", 1, "spot"), ("stanford-bunny", 4, "spot"), ("stanford-bunny", 4, "point")]


def frame_rows(renderer, cases, frames, warmup):
    from shadow_addon.core.scene import default_rig, scene_from_mesh
    from shadow_addon.reference.bench import mesh_for

    rows = []
    meshes = {}
    for name, n, kind in cases:
        if name not in meshes:
            meshes[name] = mesh_for(name)
        mesh, axes = meshes[name]
        scene = scene_from_mesh(mesh, axes, n_lights=n)
        if kind != "spot":
            scene.lights = default_rig(n, scene.center, scene.radius, type=kind)
        view = scene.camera.view(1280, 720)
        configs = [("none", {})] + [(TECH, {TECH: {"method": m}}) for m in METHODS]
        base, *timed = interleaved_timings(renderer, scene, view, configs, frames, warmup)
        row = {"scene": name, "triangles": int(len(mesh.triangles)), "lights": n, "light_type": kind}
        row["none_ms"] = base["total"]
        for method, t in zip(METHODS, timed):
            frame = renderer.render(scene, view, TECH, {TECH: {"method": method}}, read_color=False)
            info = frame.info[TECH]
            row[method] = {
                "sv_ms": t.get("shadow_volume", 0.0),
                "total_ms": t["total"],
                "ratio": t["total"] / base["total"],
                "quads_per_light": info["volume_quads_per_light"],
                "caps_per_light": info["caps_per_light"],
                "counting_per_light": info["counting_per_light"],
                "silhouette_ms": info["silhouette_ms"],
            }
        rows.append(row)
        sil, old = row["silhouette"], row["all-edges"]
        print(
            f"  {name:15s} {n} {kind:5s} 1280x720: none {row['none_ms']:7.1f} ms | silhouette {sil['total_ms']:7.1f} ms"
            f" = x{sil['ratio']:.2f} (pass {sil['sv_ms']:.1f}, numpy {sil['silhouette_ms']:.1f}, quads/light "
            f"{np.mean(sil['quads_per_light']):.0f}, caps {sum(sil['caps_per_light'])}, "
            f"{'/'.join(sorted(set(sil['counting_per_light'])))}) | all-edges {old['total_ms']:7.1f} ms "
            f"= x{old['ratio']:.2f} (quads/light {np.mean(old['quads_per_light']):.0f})",
            flush=True,
        )
    return rows


class _NoDraw:
    """Stands in for a batch: the draw call is skipped, everything else runs."""

    def draw_instanced(self, *args, **kwargs):
        pass

    def draw(self, *args, **kwargs):
        pass


def _timed(tech, ctx, settings, frames) -> float:
    """Median wall time (ms) of ``tech.run`` with the GPU idle before each call."""
    from shadow_addon.core import gpu_util

    out = []
    for _ in range(frames):
        gpu_util.sync(ctx.gbuffer.framebuffer)
        t = time.perf_counter()
        tech.run(ctx, settings)
        out.append((time.perf_counter() - t) * 1000.0)
    gpu_util.sync(ctx.gbuffer.framebuffer)
    return statistics.median(out)


def cpu_rows(renderer, meshes, frames):
    from shadow_addon.core import gpu_util
    from shadow_addon.core.scene import scene_from_mesh
    from shadow_addon.passes import gbuffer
    from shadow_addon.render.renderer import FrameContext

    tech = renderer.technique(TECH)
    settings = tech.resolve({"method": "all-edges"})
    rows = []
    for mesh in meshes:
        scene = scene_from_mesh(mesh, np.eye(4), n_lights=1)
        view = scene.camera.view(320, 240)
        renderer.render(scene, view, technique=TECH, read_color=False)  # builds and warms up
        sil = renderer.render(scene, view, technique=TECH, read_color=False)
        sil_settings = {TECH: {"method": "silhouette"}}
        sil_ms = statistics.median(
            renderer.render(scene, view, TECH, sil_settings, read_color=False).info[TECH]["silhouette_ms"]
            for _ in range(frames)
        )
        all_edges = {TECH: {"method": "all-edges"}}
        renderer.render(scene, view, TECH, all_edges, read_color=False)
        frame = renderer.render(scene, view, TECH, all_edges, read_color=False)
        gbuf = renderer._gbuffer
        ctx = FrameContext(
            renderer,
            scene,
            view,
            gbuf,
            gpu_util.view_block(view),
            gpu_util.light_block(scene.lights, scene.ambient),
            gpu_util.Timer(enabled=False),
        )
        gbuffer.run(gbuf, renderer.resources, scene, ctx.view_ubo)

        submit = _timed(tech, ctx, settings, frames)
        from shadow_addon.passes.shadow_volume import VolumeMesh

        real, real_points = tech._template, VolumeMesh.sign_points
        tech._template = (_NoDraw(), _NoDraw())
        VolumeMesh.sign_points = lambda self, shader: _NoDraw()
        try:
            python = _timed(tech, ctx, settings, frames)
        finally:
            tech._template, VolumeMesh.sign_points = real, real_points
        gpu_ms = frame.timings.get("shadow_volume", 0.0)
        info = frame.info[TECH]
        row = {
            "mesh": mesh.name,
            "triangles": int(len(mesh.triangles)),
            "instances": info["instances_per_light"],
            "python_ms": python,
            "submit_ms": submit,
            "gpu_ms": gpu_ms,
            "silhouette": {
                "silhouette_ms": sil_ms,
                "gpu_ms": sil.timings.get("shadow_volume", 0.0),
                "quads": sil.info[TECH]["volume_quads_per_light"][0],
            },
        }
        rows.append(row)
        print(
            f"  {row['mesh']:16s} {row['triangles']:8d} tris: all-edges python {python:6.2f} ms | submit "
            f"{submit:8.2f} ms | gpu-synced {gpu_ms:8.1f} ms || silhouette numpy {sil_ms:6.2f} ms | gpu-synced "
            f"{row['silhouette']['gpu_ms']:8.1f} ms ({row['silhouette']['quads']} quads)",
            flush=True,
        )
    return rows


def main(argv=None) -> int:
    p = script_parser("bench_shadow_volume.py", __doc__, frames=5, warmup=2)
    args = p.parse_args(argv)

    start = time.perf_counter()
    sizes = (10_000, 100_000) if args.quick else (10_000, 100_000, 1_000_000)
    with script_renderer(TECH) as (renderer, results):
        print("adjacency build (best of 3; bmesh once):")
        results["adjacency"], meshes = adjacency_rows(sizes, bmesh_limit=200_000 if args.quick else 2_000_000)
        print("frame time (1280x720, ratio to 'none' in the same run):")
        frames = min(args.frames, 3) if args.quick else args.frames
        results["frames"] = frame_rows(renderer, QUICK_CASES if args.quick else FRAME_CASES, frames, args.warmup)
        print("per-frame CPU time (1 light, 320x240):")
        results["cpu"] = cpu_rows(renderer, meshes[: len(sizes)], frames)
    return finish_script(results, start, args.json)


if __name__ == "__main__":
    sys.exit(main())
