"""Blender's engines (Workbench, EEVEE, Cycles) on the same scenes as our techniques: their frame times over ours
and the fidelity of both against the oracle (:mod:`.fidelity`)."""

from __future__ import annotations

import statistics
import time

from ...core.scene import default_rig, scene_from_mesh
from ...render import registry as technique_registry
from .. import metrics
from . import plan as setup  # the plan, meshes and timing loop the frame tables use too
from .fidelity import ao_radius, references
from .plan import PEER_LIGHTS, TARGET_SCENE, TARGET_SIZE, Plan


def measure_target_peers(renderer, plan: Plan, log) -> dict:
    """Workbench (shadows on) and EEVEE (1 sample) against every technique: the bunny, 4 point lights, 1280x720.

    Ours: wall-clock of ``Renderer.render`` with the colour read back to numpy, frames of all
    configurations interleaved.  Theirs: wall-clock of ``bpy.ops.render.render`` (the image left in the
    Render Result, no file written) after one warm-up frame.  Fidelity as on the dodecahedron: light 0's
    visibility against exact ray casts, AO against cosine-weighted rays at SSAO's radius."""
    from ..peers import PeerScene

    configs, labels = setup.target_configs()
    mesh, axes = setup.mesh_for(TARGET_SCENE)
    scene = setup.target_scene(mesh, axes, PEER_LIGHTS, "point")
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
    radius = ao_radius()
    ref = references(renderer, scene, view, radius)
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
                row["ao"] = metrics.continuous_metrics(peer.ambient_occlusion(engine, radius, samples=64), ao_ref)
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


def measure_peers(renderer, plan: Plan, log) -> list[dict]:
    """Blender's engines on the dodecahedron scene, against our techniques and the oracle."""
    from ..peers import PeerScene

    mesh, axes = setup.mesh_for("dodecahedron")
    scene = scene_from_mesh(mesh, axes, n_lights=1)
    scene.lights = default_rig(1, scene.center, scene.radius, type="point")
    w, h = plan.peer_size
    view = scene.camera.view(w, h)
    sets = setup.technique_sets()
    timed = setup.interleaved_timings(renderer, scene, view, setup.timed_configs(sets), plan.frames, plan.warmup)
    ours = {technique_registry.technique_label(n): t["total"] for n, t in zip(sets, timed)}
    radius = ao_radius()
    ref = references(renderer, scene, view, radius)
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
                ao = peer.ambient_occlusion(engine, radius, samples=plan.peer_samples * 4)
                row["ao"] = metrics.continuous_metrics(ao, ao_ref)
            rows.append(row)
            log(f"  peer {engine:10s} {ms:9.1f} ms  mismatch {row['shadow']['mismatch']:.4f}")
    return rows
