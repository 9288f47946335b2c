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


def _configs(sets) -> list[tuple]:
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
    configs = _configs(sets) + [(("ssao",), {"ssao": {"mode": "horizon"}})]
    return configs, [technique_registry.technique_label(n) for n in sets] + [HORIZON]


def target_scene(mesh, axes, n_lights: int, rig: str):
    scene = scene_from_mesh(mesh, axes, n_lights=n_lights)
    if rig != "spot":
        scene.lights = default_rig(n_lights, scene.center, scene.radius, type=rig)
    return scene


def script_parser(prog: str, doc: str, frames: int, warmup: int):
    """The options every ``scripts/bench_<technique>.py`` shares (``--quick``, ``--frames``, ...)."""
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
                sets = technique_sets()  # the bare render first: _timed_rows takes ratios to it
                timed = interleaved_timings(renderer, scene, view, _configs(sets), plan.frames, plan.warmup)
                labels = [technique_registry.technique_label(n) for n in sets]
                rows += _timed_rows(scene_name, len(mesh.triangles), n_lights, "spot", (w, h), labels, timed, log)
    return rows


def _timed_rows(scene_name, triangles, n_lights, rig, size, labels, timed, log) -> list[dict]:
    """One frame-table row per configuration of ``interleaved_timings``; ``timed[0]`` is the bare render."""
    base = timed[0]["total"]
    rows = []
    for label, t in zip(labels, timed):
        rows.append(
            {
                "scene": scene_name,
                "triangles": int(triangles),
                "lights": n_lights,
                "rig": rig,
                "width": size[0],
                "height": size[1],
                "technique": label,
                "frame_ms": t["total"],
                "ratio_to_none": t["total"] / base if base else None,
                "passes_ms": {k: v for k, v in t.items() if k != "total"},
            }
        )
        ratio = rows[-1]["ratio_to_none"]
        where = f"{scene_name:15s} L={n_lights} {rig:5s} {size[0]}x{size[1]}"
        log(f"  {where} {label:20s} {t['total']:8.1f} ms  x{ratio:.2f}")
    return rows


def volume_quads(renderer, scene, view) -> dict:
    """What shadow volumes drew per light (quads, caps, counting mode), from the technique's ``info``.

    That the quads are the silhouette edges, counted independently with numpy, is asserted by
    ``tests/test_shadow_volume.py``; the bench reports the counts beside the frame times."""
    frame = renderer.render(scene, view, "shadow-volume", read_color=False)
    info = frame.info.get("shadow-volume", {})
    keep = ("volume_quads_per_light", "caps_per_light", "counting_per_light", "method")
    return {k: info[k] for k in keep if k in info}


def measure_target_frames(renderer, plan: Plan, log) -> list[dict]:
    """The frames issue 15's targets name: the bunny at 1280x720 with the spot rig (1, 4, 8 lights) and 4
    point lights, every technique and combination and SSAO's horizon mode; sphere-1M with 8 lights."""
    configs, labels = target_configs()
    mesh, axes = mesh_for(TARGET_SCENE)
    rows = []
    for rig, n in [("spot", n) for n in plan.target_lights] + [("point", PEER_LIGHTS)]:
        scene = target_scene(mesh, axes, n, rig)
        view = scene.camera.view(*TARGET_SIZE)
        timed = interleaved_timings(renderer, scene, view, configs, plan.target_frames, plan.target_warmup)
        new = _timed_rows(TARGET_SCENE, len(mesh.triangles), n, rig, TARGET_SIZE, labels, timed, log)
        quads = volume_quads(renderer, scene, view)
        for row in new:
            if row["technique"] == "shadow-volume":
                row.update(quads)
        rows += new
    mesh, axes = mesh_for("sphere-1M")
    scene = target_scene(mesh, axes, 8, "spot")
    view = scene.camera.view(*TARGET_SIZE)
    configs = _configs([(), ("shadow-volume",)])
    timed = interleaved_timings(renderer, scene, view, configs, plan.target_frames, plan.target_warmup)
    new = _timed_rows("sphere-1M", len(mesh.triangles), 8, "spot", TARGET_SIZE, ["none", "shadow-volume"], timed, log)
    new[1].update(volume_quads(renderer, scene, view))
    return rows + new


def measure_target_peers(renderer, plan: Plan, log) -> dict:
    """Workbench (shadows on) and EEVEE (1 sample) against every technique: the bunny, 4 point lights, 1280x720.

    Ours: wall-clock of ``Renderer.render`` with the colour read back to numpy, frames of all
    configurations interleaved.  Theirs: wall-clock of ``bpy.ops.render.render`` (the image left in the
    Render Result, no file written) after one warm-up frame.  Fidelity as on the dodecahedron: light 0's
    visibility against exact ray casts, AO against cosine-weighted rays at SSAO's radius."""
    from ..core.settings import defaults
    from .peers import PeerScene

    configs, labels = target_configs()
    mesh, axes = mesh_for(TARGET_SCENE)
    scene = target_scene(mesh, axes, PEER_LIGHTS, "point")
    w, h = TARGET_SIZE
    view = scene.camera.view(w, h)
    walls = [[] for _ in configs]
    for i in range(plan.target_warmup + plan.target_frames):
        for j, (names, settings) in enumerate(configs):
            start = time.perf_counter()
            renderer.render(scene, view, names, settings, read_color=True)
            if i >= plan.target_warmup:
                walls[j].append((time.perf_counter() - start) * 1000.0)
    ours = {label: statistics.median(t) for label, t in zip(labels, walls)}
    ao_radius = defaults(technique_registry.REGISTRY["ssao"].SETTINGS)["radius"]
    ref = references(renderer, scene, view, ao_radius)
    exact, mask, ao_ref = ref["exact"], ref["mask"], ref["ao"]
    techniques = []
    for label, (names, settings) in zip(labels, configs):
        row = {"technique": label, "frame_ms": ours[label]}
        if label != "none":
            frame = renderer.render(scene, view, names, settings, passes=True)
            if "visibility" in frame.passes:
                row["shadow"] = metrics.shadow_metrics(frame.passes["visibility"][0], exact, mask)
            if "ao" in frame.passes:
                row["ao"] = metrics.continuous_metrics(frame.passes["ao"], ao_ref)
        techniques.append(row)
        log(f"  ours {label:20s} {ours[label]:8.1f} ms (with read-back)")
    engines = []
    with PeerScene(scene, w, h) as peer:
        for engine in ("workbench", "eevee"):
            peer.configure(engine, 1)
            peer.time_frame()  # warm-up (EEVEE compiles its shaders here)
            ms = statistics.median(peer.time_frame() for _ in range(plan.target_peer_frames)) * 1000.0
            row = {
                "engine": engine,
                "samples": 1 if engine == "eevee" else None,
                "frame_ms": ms,
                "ratio_to_ours": {k: ms / v for k, v in ours.items() if v > 0},
                "shadow": metrics.shadow_metrics(peer.visibility(engine, 0, 1), exact, mask),
            }
            if engine == "eevee":
                ee = peer.bl.eevee
                row["settings"] = {
                    k: getattr(ee, k)
                    for k in ("shadow_resolution_scale", "shadow_ray_count", "shadow_step_count", "use_shadows")
                    if hasattr(ee, k)
                }
                row["ao_samples"] = 64
                row["ao"] = metrics.continuous_metrics(peer.ambient_occlusion(engine, ao_radius, samples=64), ao_ref)
            engines.append(row)
            log(f"  peer {engine:10s} {ms:9.1f} ms  mismatch {row['shadow']['mismatch']:.4f}")
    return {
        "scene": TARGET_SCENE,
        "triangles": int(len(mesh.triangles)),
        "lights": PEER_LIGHTS,
        "rig": "point",
        "width": w,
        "height": h,
        "ours": techniques,
        "engines": engines,
    }


def target_checks(frames: list[dict], peers: dict | None) -> list[dict]:
    """Issue 15's targets, each ``{"target", "measured", "limit", "met"}`` (a ratio: lower or higher is better)."""
    checks = []

    def add(target, measured, limit, higher=False):
        met = measured is not None and (measured >= limit if higher else measured <= limit)
        checks.append({"target": target, "measured": measured, "limit": limit, "higher_is_better": higher, "met": met})

    def ratio(scene, lights, rig, technique):
        for r in frames:
            if (r["scene"], r["lights"], r.get("rig", "spot"), r["technique"]) == (scene, lights, rig, technique):
                return r["ratio_to_none"]
        return None

    b = TARGET_SCENE
    for rig, lights in (("spot", 1), ("spot", 4), ("point", 4)):
        add(f"ssao (hemisphere 64) x bare, {lights} {rig}", ratio(b, lights, rig, "ssao"), 2.5)
        add(f"ssao (horizon) x bare, {lights} {rig}", ratio(b, lights, rig, HORIZON), 2.0)
    for rig, lights in (("spot", 1), ("spot", 4), ("spot", 8), ("point", 4)):
        add(f"shadow-map x bare, {lights} {rig}", ratio(b, lights, rig, "shadow-map"), 1.0 + 0.5 * lights)
    add("shadow-volume x bare, sphere-1M, 8 spot", ratio("sphere-1M", 8, "spot", "shadow-volume"), 10.0)
    for rig in ("spot", "point"):
        add(f"shadow-volume x bare, 4 {rig}", ratio(b, 4, rig, "shadow-volume"), 4.0)
    if peers:
        for e in peers["engines"]:
            limit = 3.0 if e["engine"] == "workbench" else 10.0
            for label, x in e["ratio_to_ours"].items():
                if label != "none":
                    add(f"{e['engine']} / {label}, {peers['lights']} point", x, limit, higher=True)
    return checks


def scaling(frames: list[dict]) -> list[dict]:
    """Per technique and size: the cost over the bare render, per light (slope over light counts, per scene)
    and per million triangles (slope over scenes, per light count)."""
    out = []
    extra = {}
    for r in frames:
        base = next(
            (
                b["frame_ms"]
                for b in frames
                if b["technique"] == "none"
                and (b["scene"], b["lights"], b["width"]) == (r["scene"], r["lights"], r["width"])
            ),
            None,
        )
        if r["technique"] != "none" and base is not None:
            extra.setdefault((r["technique"], r["width"], r["height"]), []).append(
                (r["scene"], r["triangles"], r["lights"], r["frame_ms"] - base)
            )
    for (technique, w, h), pts in extra.items():
        per_light = {}
        for scene in sorted({p[0] for p in pts}):
            xs = [(p[2], p[3]) for p in pts if p[0] == scene]
            if len({x for x, _ in xs}) > 1:
                per_light[scene] = float(np.polyfit(*zip(*xs), 1)[0])
        per_mtri = {}
        for lights in sorted({p[2] for p in pts}):
            xs = [(p[1] / 1e6, p[3]) for p in pts if p[2] == lights]
            if len({x for x, _ in xs}) > 1:
                per_mtri[lights] = float(np.polyfit(*zip(*xs), 1)[0])
        out.append(
            {"technique": technique, "width": w, "height": h, "ms_per_light": per_light, "ms_per_mtriangles": per_mtri}
        )
    return out


def references(renderer, scene, view, ao_radius: float) -> dict:
    """What the peer tables score against: the bare frame's surface, light 0's exact visibility and mask,
    and ray-traced AO (64 rays) on a seeded subset of 2000 surface pixels."""
    from .oracle import Oracle

    frame = renderer.render(scene, view, "none", passes=True)
    pos, nor = frame.passes["position"], frame.passes["normal"]
    oracle = Oracle(scene)
    rows_px = np.argwhere(np.all(np.isfinite(pos), axis=-1))
    subset = rows_px[np.random.default_rng(0).permutation(len(rows_px))[:2000]]
    return {
        "exact": oracle.shadow_visibility(pos, nor, scene.lights[0]),
        "mask": light_mask(scene.lights[0], pos, nor),
        "ao": oracle.ambient_occlusion(pos, nor, ao_radius, rays=64, pixels=subset),
    }


def measure_peers(renderer, plan: Plan, log) -> list[dict]:
    """Blender's engines on the dodecahedron scene, against our techniques and the oracle."""
    from .peers import PeerScene

    mesh, axes = mesh_for("dodecahedron")
    scene = scene_from_mesh(mesh, axes, n_lights=1)
    scene.lights = default_rig(1, scene.center, scene.radius, type="point")
    w, h = plan.peer_size
    view = scene.camera.view(w, h)
    sets = technique_sets()
    timed = interleaved_timings(renderer, scene, view, _configs(sets), plan.frames, plan.warmup)
    ours = {technique_registry.technique_label(n): t["total"] for n, t in zip(sets, timed)}
    ao_radius = 0.5 * scene.radius
    ref = references(renderer, scene, view, ao_radius)
    exact, mask, ao_ref = ref["exact"], ref["mask"], ref["ao"]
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
        log("targets: the bunny at 1280x720, sphere-1M with 8 lights")
        results["target_frames"] = measure_target_frames(renderer, plan, log)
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
            log(f"peers on the bunny, {PEER_LIGHTS} point lights, {TARGET_SIZE[0]}x{TARGET_SIZE[1]}")
            results["target_peers"] = measure_target_peers(renderer, plan, log)
            checkpoint(results)
        results["targets"] = target_checks(results["target_frames"], results.get("target_peers"))
        results["scaling"] = scaling(results["frames"])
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
    out += targets_markdown(results)
    if results.get("target_peers"):
        out += ["", "## Speed against Blender's engines (the README's table)", "", speed_table(results)]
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


def _fidelity_cells(r: dict) -> str:
    sh, ao = r.get("shadow"), r.get("ao")
    cells = [f"{sh['mismatch']:.4f}", f"{sh['interior_mismatch']:.4f}"] if sh else ["-", "-"]
    cells += [f"{ao['mae']:.3f}", f"{ao['correlation']:.3f}"] if ao else ["-", "-"]
    return " | ".join(cells)


def targets_markdown(results: dict) -> list[str]:
    """The targets table, the bunny's frames, Blender's engines on the bunny and the scaling table."""
    out = []
    if results.get("targets"):
        met = sum(c["met"] for c in results["targets"])
        out += [
            "",
            "## Targets",
            "",
            f"{met} of {len(results['targets'])} met. Ratios to the bare render (`none`) of the same run and scene, "
            "1280x720, every pass rendered in every frame; engine ratios are the engine's frame time over ours.",
            "",
            "| target | measured | limit | met |",
            "| --- | ---: | ---: | --- |",
        ]
        for c in results["targets"]:
            sign = ">=" if c["higher_is_better"] else "<="
            value = "-" if c["measured"] is None else f"{c['measured']:.2f}"
            out.append(f"| {c['target']} | {value} | {sign} {c['limit']:.2f} | {'yes' if c['met'] else '**no**'} |")
    if results.get("target_frames"):
        out += [
            "",
            "## The bunny at 1280x720 and sphere-1M with 8 lights",
            "",
            "`spot`: the default rig of spot lights; `point`: the same placements as point lights (cube maps).",
            "",
            "| scene | triangles | lights | rig | technique | frame ms | × none | passes (ms) | volume quads / light |",
            "| --- | ---: | ---: | --- | --- | ---: | ---: | --- | --- |",
        ]
        for r in results["target_frames"]:
            passes = ", ".join(f"{k} {v:.1f}" for k, v in r["passes_ms"].items())
            quads = r.get("volume_quads_per_light")
            out.append(
                f"| {r['scene']} | {r['triangles']} | {r['lights']} | {r['rig']} | {r['technique']} | "
                f"{r['frame_ms']:.1f} | {r['ratio_to_none']:.2f} | {passes} | "
                f"{', '.join(str(q) for q in quads) if quads else '-'} |"
            )
    tp = results.get("target_peers")
    if tp:
        labels = [t["technique"] for t in tp["ours"]]
        out += [
            "",
            f"## Blender's engines on the bunny ({tp['lights']} point lights, {tp['width']}x{tp['height']})",
            "",
            "Wall-clock per frame: ours is `Renderer.render` with the colour read back to numpy; Blender's is "
            "`bpy.ops.render.render` (no file written) after a warm-up frame. Workbench with shadows on (its one "
            "directional shadow), EEVEE at 1 sample (its shadow settings at their defaults, listed in "
            "`bench/results.json`; its AO column at 64 samples). Fidelity columns as on the dodecahedron: light 0 "
            "against exact ray casts, AO against ray-traced AO at SSAO's radius.",
            "",
            "| renderer | frame ms | "
            + " | ".join(f"× {t}" for t in labels if t != "none")
            + " | mismatch | interior mismatch | AO MAE | AO correlation |",
            "| --- | ---: | " + " | ".join("---:" for t in labels if t != "none") + " | ---: | ---: | ---: | ---: |",
        ]
        for e in tp["engines"]:
            ratios = " | ".join(f"{e['ratio_to_ours'][t]:.1f}" for t in labels if t != "none")
            name = e["engine"] + (f" ({e['samples']} sample)" if e.get("samples") else "")
            out.append(f"| {name} | {e['frame_ms']:.0f} | {ratios} | {_fidelity_cells(e)} |")
        blanks = " | ".join("" for t in labels if t != "none")
        for t in tp["ours"]:
            out.append(f"| ours: {t['technique']} | {t['frame_ms']:.0f} | {blanks} | {_fidelity_cells(t)} |")
    if results.get("scaling"):
        out += [
            "",
            "## Scaling",
            "",
            "Cost over the bare render: per light (the slope over 1, 4, 8 lights on one scene) and per million "
            "triangles (the slope over the scenes at one light count), from the frame table above.",
            "",
            "| technique | size | ms per light (by scene) | ms per M triangles (by light count) |",
            "| --- | --- | --- | --- |",
        ]
        for r in results["scaling"]:
            per_light = ", ".join(f"{k} {v:.1f}" for k, v in r["ms_per_light"].items()) or "-"
            per_m = ", ".join(f"{k} lights {v:.0f}" for k, v in r["ms_per_mtriangles"].items()) or "-"
            out.append(f"| {r['technique']} | {r['width']}x{r['height']} | {per_light} | {per_m} |")
    return out


SPEED_BEGIN = "<!-- speed table: scripts/bench.py writes this block from bench/results.json -->"
SPEED_END = "<!-- end of speed table -->"


def speed_table(results: dict) -> str:
    """The README's short speed table: each technique on the bunny with 4 point lights at 1280x720, in
    milliseconds, and how many times faster than Workbench (shadows on) and EEVEE (1 sample) it is."""
    tp = results.get("target_peers")
    if not tp:
        return ""
    engines = {e["engine"]: e for e in tp["engines"]}
    wb, ee = engines["workbench"], engines["eevee"]
    m = results["machine"]
    lines = [
        f"The bunny ({tp['triangles']} triangles), {tp['lights']} point lights, {tp['width']}x{tp['height']}, on "
        f"`{m['gpu_renderer']}` with {m['cpus']} CPUs (`scripts/bench.py`, {results['date']}): Workbench with shadows "
        f"{wb['frame_ms']:.0f} ms a frame, EEVEE at 1 sample {ee['frame_ms']:.0f} ms, each measured next to ours "
        "in the same run.",
        "",
        "| technique | ms a frame | × faster than Workbench | × faster than EEVEE |",
        "| --- | ---: | ---: | ---: |",
    ]
    for t in tp["ours"]:
        label = t["technique"]
        lines.append(
            f"| `{label}` | {t['frame_ms']:.0f} | {wb['ratio_to_ours'][label]:.1f} | {ee['ratio_to_ours'][label]:.1f} |"
        )
    return "\n".join(lines)


def with_speed_table(readme: str, results: dict) -> str:
    """``readme`` with the block between SPEED_BEGIN and SPEED_END replaced by :func:`speed_table`."""
    head, rest = readme.split(SPEED_BEGIN, 1)
    _, tail = rest.split(SPEED_END, 1)
    return f"{head}{SPEED_BEGIN}\n{speed_table(results)}\n{SPEED_END}{tail}"


def short_table(results: dict) -> str:
    """The last thing the script prints: the biggest scene and size per technique."""
    frames = results["frames"]
    if not frames:
        return ""
    big = max(frames, key=lambda r: (r["triangles"], r["width"] * r["height"], r["lights"]))
    rows = [r for r in frames if (r["scene"], r["lights"], r["width"]) == (big["scene"], big["lights"], big["width"])]
    lines = []
    checks = results.get("targets") or []
    if checks:  # the targets first, so the frame table stays last
        lines.append(f"targets: {sum(c['met'] for c in checks)} of {len(checks)} met")
        lines += [
            f"  not met: {c['target']}: {c['measured']:.2f} (limit {c['limit']:.2f})"
            for c in checks
            if not c["met"] and c["measured"] is not None
        ]
    lines.append(f"{big['scene']}, {big['lights']} lights, {big['width']}x{big['height']}:")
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
