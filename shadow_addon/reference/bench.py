"""Benchmark suite behind ``scripts/bench.py``: techniques vs the bare render, peers, mesh prep, memory.

Every speed figure is a median over several frames after a warm-up, each frame's
passes timed after a GPU sync (``Frame.timings``), and reported as a ratio to a
baseline measured in the same run (these machines are noisy).  Fidelity figures use
the same definitions as the technique tests (``reference.metrics``).
"""

from __future__ import annotations

import os
import platform
import statistics
import time

import numpy as np

from ..core.mesh import load_obj
from ..core.scene import default_rig, light_mask, scene_from_mesh
from ..core.synthetic import sphere_for
from ..render import registry as technique_registry
from . import metrics

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ASSETS = os.path.join(ROOT, "assets")  # the test meshes ship with the repository


class Plan:
    """What one run measures; ``quick`` fits a CI smoke run (under two minutes)."""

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


def mesh_for(name: str):
    if name == "sphere-1M":
        return sphere_for(1_000_000), np.eye(4)
    return load_obj(os.path.join(ASSETS, name + ".obj"))


def technique_sets() -> list[tuple[str, ...]]:
    return [()] + technique_registry.expand_all()


TIMED_SETTINGS = {"shadow-map": {"reuse_depth": False}}
"""Benchmarked frames render every pass: shadow maps would otherwise skip their depth passes
on a scene that does not move (the viewport's idle case, timed by bench_shadow_map.py)."""


def _configs(sets) -> list[tuple]:
    return [(names, {n: TIMED_SETTINGS[n] for n in names if n in TIMED_SETTINGS}) for names in sets]


def script_parser(prog: str, doc: str, frames: int, warmup: int):
    """The options every ``scripts/bench_<technique>.py`` shares (``--quick``, ``--frames``, ...)."""
    import argparse

    p = argparse.ArgumentParser(prog=prog, description=doc.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="a small plan (smoke run)")
    p.add_argument("--frames", type=int, default=frames, help="timed frames per configuration (median)")
    p.add_argument("--warmup", type=int, default=warmup, help="untimed frames before each configuration")
    p.add_argument("--json", default=None, help="write all figures to this JSON file")
    return p


def finish_script(results: dict, start: float, json_path: str | None) -> int:
    """Record the duration, write the JSON if asked (atomically) and say so."""
    from ..output import files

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


def measure_frames(renderer, plan: Plan, log) -> list[dict]:
    rows = []
    for scene_name in plan.scenes:
        mesh, axes = mesh_for(scene_name)
        for n_lights in plan.lights:
            scene = scene_from_mesh(mesh, axes, n_lights=n_lights)
            for w, h in plan.sizes:
                view = scene.camera.view(w, h)
                sets = technique_sets()
                timed = interleaved_timings(renderer, scene, view, _configs(sets), plan.frames, plan.warmup)
                base = timed[0]["total"]  # technique_sets() starts with the bare render
                for names, t in zip(sets, timed):
                    label = technique_registry.technique_label(names)
                    row = {
                        "scene": scene_name,
                        "triangles": int(len(mesh.triangles)),
                        "lights": n_lights,
                        "width": w,
                        "height": h,
                        "technique": label,
                        "frame_ms": t["total"],
                        "ratio_to_none": t["total"] / base if base else None,
                        "passes_ms": {k: v for k, v in t.items() if k != "total"},
                    }
                    rows.append(row)
                    log(
                        f"  {scene_name:15s} L={n_lights} {w}x{h} {label:20s} {t['total']:8.1f} ms"
                        f"  x{row['ratio_to_none']:.2f}"
                    )
    return rows


def measure_peers(renderer, plan: Plan, log) -> list[dict]:
    """Blender's engines on the dodecahedron scene, against our techniques and the oracle."""
    from .oracle import Oracle
    from .peers import PeerScene

    mesh, axes = mesh_for("dodecahedron")
    scene = scene_from_mesh(mesh, axes, n_lights=1)
    scene.lights = default_rig(1, scene.center, scene.radius, type="point")
    w, h = plan.peer_size
    view = scene.camera.view(w, h)
    sets = technique_sets()
    timed = interleaved_timings(renderer, scene, view, _configs(sets), plan.frames, plan.warmup)
    ours = {technique_registry.technique_label(n): t["total"] for n, t in zip(sets, timed)}
    frame = renderer.render(scene, view, "none", passes=True)
    pos, nor = frame.passes["position"], frame.passes["normal"]
    oracle = Oracle(scene)
    exact = oracle.shadow_visibility(pos, nor, scene.lights[0])
    mask = light_mask(scene.lights[0], pos, nor)
    ao_radius = 0.5 * scene.radius
    rows_px = np.argwhere(np.all(np.isfinite(pos), axis=-1))
    subset = rows_px[np.random.default_rng(0).permutation(len(rows_px))[:2000]]
    ao_ref = oracle.ambient_occlusion(pos, nor, ao_radius, rays=64, pixels=subset)
    rows = []
    with PeerScene(scene, w, h) as peer:
        for engine in plan.peer_engines:
            peer.frame(engine, plan.peer_samples)  # warm-up (EEVEE compiles its shaders here)
            secs = [peer.frame(engine, plan.peer_samples)[1] for _ in range(max(1, plan.frames - 2))]
            ms = statistics.median(secs) * 1000.0
            vis = peer.visibility(engine, 0, plan.peer_samples)
            row = {
                "engine": engine,
                "width": w,
                "height": h,
                "samples": plan.peer_samples if engine != "workbench" else None,
                "frame_ms": ms,
                "ratio_to_ours": {k: ms / v for k, v in ours.items() if v > 0},
                "shadow": metrics.shadow_metrics(vis, exact, mask),
            }
            if engine != "workbench":
                ao = peer.ambient_occlusion(engine, ao_radius, samples=plan.peer_samples * 4)
                row["ao"] = metrics.continuous_metrics(ao, ao_ref)
            rows.append(row)
            log(f"  peer {engine:10s} {ms:9.1f} ms  mismatch {row['shadow']['mismatch']:.4f}")
    return rows


def measure_prep(renderer, plan: Plan, log) -> list[dict]:
    """Welding, adjacency and GPU upload time for synthetic meshes of growing size."""
    from ..core.mesh import TriMesh, weld
    from ..core.resources import Resources
    from ..passes import gbuffer

    rows = []
    sh = gbuffer.shader()
    for target in plan.prep_sizes:
        mesh = sphere_for(target)
        split = mesh.positions[mesh.triangles].reshape(-1, 3)  # unwelded: every corner its own vertex
        t0 = time.perf_counter()
        pos, tri = weld(split, np.arange(len(split)).reshape(-1, 3))
        t1 = time.perf_counter()
        fresh = TriMesh(pos, tri)
        _ = fresh.edges
        t2 = time.perf_counter()
        res = Resources()
        res.gbuffer_batches(sh, fresh)
        t3 = time.perf_counter()
        res.free()
        row = {
            "triangles": int(len(tri)),
            "weld_ms": (t1 - t0) * 1000,
            "edges_ms": (t2 - t1) * 1000,
            "upload_ms": (t3 - t2) * 1000,
        }
        rows.append(row)
        log(
            f"  prep {row['triangles']:9d} tris  weld {row['weld_ms']:7.1f}  edges {row['edges_ms']:7.1f}  "
            f"upload {row['upload_ms']:7.1f} ms"
        )
    return rows


def measure_memory(renderer, log) -> list[dict]:
    """GPU bytes of the frame targets and of each technique's textures, for 1 and 4 lights."""
    mesh, axes = mesh_for("dodecahedron")
    rows = []
    for n_lights in (1, 4):
        scene = scene_from_mesh(mesh, axes, n_lights=n_lights)
        view = scene.camera.view(1280, 720)
        for names in technique_sets():
            frame = renderer.render(scene, view, names, read_color=False)
            tech_bytes = sum(int(i.get("gpu_bytes", 0)) for i in frame.info.values())
            rows.append(
                {
                    "technique": frame.technique,
                    "lights": n_lights,
                    "width": 1280,
                    "height": 720,
                    "frame_targets_bytes": renderer.target_bytes(),
                    "technique_bytes": tech_bytes,
                    "technique_bytes_per_light": tech_bytes / n_lights,
                }
            )
    return rows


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


def run(quick: bool, log=print, peers: bool = True, checkpoint=None, sweep=None) -> dict:
    """Measure everything; ``checkpoint(results)`` is called after each section (partial results survive).

    ``sweep`` is a callable ``sweep(log) -> dict`` (``shadow_addon.sweep.bench.measure``, one layer
    up: the caller passes it) that adds the sweep throughput section; None leaves it out."""
    from ..render.renderer import Renderer
    from . import peers as _peers  # noqa: F401  (import everything now: a long run must not mix code versions)

    checkpoint = checkpoint or (lambda results: None)
    plan = Plan(quick)
    start = time.perf_counter()
    with Renderer() as renderer:
        results = {"quick": quick, "machine": machine(), "date": time.strftime("%Y-%m-%d %H:%M:%S %Z")}
        results["techniques"] = [technique_registry.technique_label(t) for t in technique_sets()]
        log("frames (median ms, ratio to the bare lit render)")
        results["frames"] = measure_frames(renderer, plan, log)
        checkpoint(results)
        log("mesh preparation")
        results["mesh_prep"] = measure_prep(renderer, plan, log)
        log("memory")
        results["memory"] = measure_memory(renderer, log)
        checkpoint(results)
        if peers:
            log("peers (Blender's engines)")
            results["peers"] = measure_peers(renderer, plan, log)
            checkpoint(results)
    if sweep is not None:
        log("sweep throughput (items per second)")
        results["sweep"] = sweep(log)
    results["duration_s"] = time.perf_counter() - start
    return results


# -- reports ------------------------------------------------------------------------------------


def markdown(results: dict) -> str:
    m = results["machine"]
    out = [
        "# Benchmarks",
        "",
        "Regenerated by `scripts/bench.py`" + (" --quick" if results["quick"] else "") + f" on {results['date']}"
        f" in {results['duration_s']:.0f} s. Machine: {m['processor']}, {m['cpus']} CPUs, GPU `{m['gpu_renderer']}`"
        f" ({m['gpu_backend']}), Blender {m['blender_version']}. Times are medians in milliseconds; ratios are to the"
        " bare lit render (technique `none`) of the same scene, lights and size, measured in the same run, with"
        " frames of all techniques interleaved. Every pass runs in every frame (`shadow-map` re-renders its depth"
        " maps although nothing moved; `scripts/bench_shadow_map.py` also times the idle case that reuses them).",
        "",
        "## Frame time by technique",
        "",
        "| scene | triangles | lights | size | technique | frame ms | × none | passes (ms) |",
        "| --- | ---: | ---: | --- | --- | ---: | ---: | --- |",
    ]
    for r in results["frames"]:
        passes = ", ".join(f"{k} {v:.1f}" for k, v in r["passes_ms"].items())
        out.append(
            f"| {r['scene']} | {r['triangles']} | {r['lights']} | {r['width']}x{r['height']} | {r['technique']} | "
            f"{r['frame_ms']:.1f} | {r['ratio_to_none']:.2f} | {passes} |"
        )
    if results.get("peers"):
        labels = [t for t in results["techniques"] if t != "none"] or ["none"]
        out += [
            "",
            "## Blender's engines on the same scene",
            "",
            "Dodecahedron scene, one point light. Shadow fidelity is measured as for our techniques (visibility from a "
            "shadowed / unshadowed render pair, against exact ray-cast visibility); AO against cosine-weighted rays of "
            "the same radius. Ratios are the engine's frame time over ours.",
            "",
            "| engine | size | samples | frame ms | "
            + " | ".join(f"× {t}" for t in labels)
            + " | mismatch | interior mismatch | AO MAE | AO correlation |",
            "| --- | --- | ---: | ---: | " + " | ".join("---:" for _ in labels) + " | ---: | ---: | ---: | ---: |",
        ]
        for r in results["peers"]:
            ao = r.get("ao") or {}
            ratios = " | ".join(f"{r['ratio_to_ours'].get(t, float('nan')):.1f}" for t in labels)
            out.append(
                f"| {r['engine']} | {r['width']}x{r['height']} | {r['samples'] or '-'} | {r['frame_ms']:.0f} | "
                f"{ratios} | "
                f"{r['shadow']['mismatch']:.4f} | {r['shadow']['interior_mismatch']:.4f} | "
                + (f"{ao['mae']:.3f} | {ao['correlation']:.3f} |" if ao else "- (no AO) | - |")
            )
    out += [
        "",
        "## Mesh preparation",
        "",
        "| triangles | weld ms | edges ms | GPU upload ms |",
        "| ---: | ---: | ---: | ---: |",
    ]
    for r in results["mesh_prep"]:
        out.append(f"| {r['triangles']} | {r['weld_ms']:.1f} | {r['edges_ms']:.1f} | {r['upload_ms']:.1f} |")
    out += [
        "",
        "## GPU memory at 1280x720",
        "",
        "| technique | lights | frame targets (MiB) | technique (MiB) | per light (MiB) |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for r in results["memory"]:
        out.append(
            f"| {r['technique']} | {r['lights']} | {r['frame_targets_bytes'] / 2**20:.1f} | "
            f"{r['technique_bytes'] / 2**20:.1f} | {r['technique_bytes_per_light'] / 2**20:.2f} |"
        )
    if results.get("sweep"):
        out += sweep_markdown(results["sweep"])
    return "\n".join(out) + "\n"


def short_table(results: dict) -> str:
    """The last thing the script prints: the biggest scene and size per technique."""
    frames = results["frames"]
    if not frames:
        return ""
    big = max(frames, key=lambda r: (r["triangles"], r["width"] * r["height"], r["lights"]))
    rows = [r for r in frames if (r["scene"], r["lights"], r["width"]) == (big["scene"], big["lights"], big["width"])]
    lines = [f"{big['scene']}, {big['lights']} lights, {big['width']}x{big['height']}:"]
    lines += [f"  {r['technique']:22s} {r['frame_ms']:8.1f} ms  x{r['ratio_to_none']:.2f}" for r in rows]
    return "\n".join(lines)


def sweep_markdown(result: dict) -> list[str]:
    """The benchmark page's section on sweep throughput (what ``shadow_addon.sweep.bench.measure`` returns)."""
    out = [
        "",
        "## Sweep throughput",
        "",
        f"{result['items']} items ({len(result['meshes'])} meshes x shadow-map 4 settings, shadow-volume 2, ssao 4; "
        f"{result['width']}x{result['height']}, default rig, one frame, PNG + sidecar each), all in one run: plain "
        "`scripts/render.py` called once per technique and setting (all meshes per call), then `scripts/sweep.py`'s "
        "runner on a fresh LocalCluster. Totals include start-up (processes, GPU contexts, the cluster); "
        "'once started' counts from the first submitted item to the last finished one.",
        "",
        *(
            [
                f"Load average (1, 5, 15 min) before: {', '.join(f'{v:.1f}' for v in result['load_average_before'])}; "
                f"after: {', '.join(f'{v:.1f}' for v in result['load_average_after'])}.",
                "",
            ]
            if result.get("load_average_before")
            else []
        ),
        "| how | seconds | items/s | × sequential | items/s once started | cluster start s |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in result["runs"]:
        started = f"{r['render_items_per_s']:.2f}" if r.get("render_items_per_s") else "-"
        cluster = f"{r['cluster_s']:.1f}" if r.get("cluster_s") is not None else "-"
        out.append(
            f"| {r['how']} | {r['seconds']:.1f} | {r['items_per_s']:.2f} | {r['ratio_to_sequential']:.2f} | "
            f"{started} | {cluster} |"
        )
    return out
