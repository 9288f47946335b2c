"""The scale section (issue 23): F12 through the installed add-on on the scenes users build, against Workbench and
EEVEE in the same process.

Scenes are built in Blender (``bpy``) as a user has them: N distinct small meshes of varied shapes and colours
on a 40 m floor, geometry-nodes instances of a ~2k-triangle sphere, one big mesh, each lit by a sun and a spot
and seen by one camera; and 49 meshes on a 60 m floor under a sun, whose shadow-map visibility is scored against
the oracle's exact ray casts.  Each scene is timed in one child process (a fresh Blender, the add-on installed
from the extension zip into a private user folder, as a user installs it): for every configuration (the
toolkit's engine with each technique, Workbench with shadows, EEVEE at 1 sample) an untimed warm-up F12, then
warm F12s, their median reported.  Every configuration renders with Blender's Persistent Data on (Render >
Performance > Final Render, ``render.use_persistent_data``; off with ``persistent_data=False``): Blender then keeps
the toolkit's engine and its render depsgraph between F12s, while Workbench and EEVEE, which render in a GPU
context of their own, are refused it by Blender and build the depsgraph each time, as without it (measured:
no change in their times); on the 2,000 objects, each technique also times "move one object, F12 again"
against its warm frame.  The parent works out the scaling table and issue 23's targets from the children's
numbers (:func:`scale_targets`, :func:`scaling_rows`).

The children run :mod:`.scale_child` (``python -m shadow_addon.reference.bench.scale_child SPEC.json OUT.json``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

from .plan import ROOT

TECHNIQUES = ("shadow-map", "shadow-volume", "ssao+shadow-map", "ssao+shadow-volume")
"""The engine's technique identifiers timed (as the panel's menu names them)."""

PEERS = ("workbench", "eevee")

INSTANCE_LIMIT = 50_000_000
"""The Triangle Limit the instances scene renders with (its 19.8M triangles; every other scene keeps the default,
automatic limit): the automatic one is half the free memory on llvmpipe, so on a machine shared with other work it
refused some of the techniques and not others within one run."""


class ScalePlan:
    """What the scale section measures; ``quick`` is the smoke variant (tiny counts, a small frame, seconds a scene)."""

    def __init__(self, quick: bool):
        self.quick = quick
        self.persistent_data = True  # Blender's Persistent Data in every configuration (see the module's text)
        self.size = (160, 90) if quick else (640, 360)
        self.frames = 2 if quick else 3  # warm F12s per configuration, after one untimed warm-up
        self.slow_s = 20.0  # a configuration whose warm-up F12 takes longer is timed once (recorded as n = 1)
        self.objects = [20] if quick else [100, 1000, 2000, 10000]
        self.target_objects = 20 if quick else 2000  # issue 23's 2,000-object lines (and the moved object)
        self.instances = 49 if quick else 10000  # a square grid of points
        self.big = [20_000] if quick else [500_000, 2_000_000, 4_000_000]
        self.target_big = 20_000 if quick else 2_000_000
        self.field = 49

    def scenes(self) -> list[dict]:
        """The scenes, in the order they are timed (one spec dict each): those issue 23's targets name first
        (quickest first), so that a run cut short on a loaded machine has them; the report lists them by kind and
        size."""
        out = [
            {"name": f"{n} objects", "kind": "objects", "count": n, "move": n == self.target_objects}
            for n in self.objects
        ]
        out.append(
            {
                "name": f"{self.instances} instances",
                "kind": "instances",
                "count": self.instances,
                "max_triangles": INSTANCE_LIMIT,
            }
        )
        out += [{"name": f"{t / 1e6:g}M triangles", "kind": "big", "count": t} for t in self.big]
        out.append({"name": f"{self.field} meshes, 60 m floor", "kind": "field", "count": self.field})
        first = [("field", self.field), ("objects", self.target_objects), ("big", self.target_big)]
        first.append(("instances", self.instances))  # the slowest (Workbench takes minutes an F12) last

        def order(s):
            key = (s["kind"], s["count"])
            return first.index(key) if key in first else len(first)

        return sorted(out, key=order)

    @staticmethod
    def report_order(scenes: list[dict]) -> list[dict]:
        """Scenes by kind (objects, instances, big meshes, the field) and size."""
        kinds = ("objects", "instances", "big", "field")
        return sorted(scenes, key=lambda s: (kinds.index(s["kind"]) if s["kind"] in kinds else 9, s["count"]))


# ----------------------------------------------------------------------------------------------------------------
# The parent: build the zip, run the children, work out the table and the targets


def build_zip(out_dir: str) -> str:
    """The extension zip of this tree (``scripts/build_extension.py``), as a user installs it."""
    proc = subprocess.run(
        [sys.executable, os.path.join(ROOT, "scripts", "build_extension.py"), out_dir],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"scripts/build_extension.py failed: {(proc.stderr or proc.stdout).strip()[-500:]}")
    return proc.stdout.strip().splitlines()[-1]


def measure_scale(
    quick: bool,
    log=print,
    timeout_s: float = 3600.0,
    one_process: bool | None = None,
    checkpoint=None,
    only: list[str] | None = None,
    persistent_data: bool = True,
) -> dict:
    """Run every scene of :class:`ScalePlan` (a child process each; all in one when ``one_process``, the quick
    default) and return the section: the scenes' figures, the scaling rows and the targets.  ``checkpoint(section)``
    is called after each child with the section so far (a long run cut short keeps what it measured).  ``only``:
    just the scenes of those names (:func:`merged` puts them into an earlier section); ``persistent_data``: Blender's
    Persistent Data setting in every configuration."""
    plan = ScalePlan(quick)
    plan.persistent_data = persistent_data
    specs = plan.scenes()
    if only:
        unknown = sorted(set(only) - {s["name"] for s in specs})
        if unknown:
            raise ValueError(
                f"no scale scene named {', '.join(map(repr, unknown))} (the scenes: "
                f"{', '.join(s['name'] for s in specs)})"
            )
        specs = [s for s in specs if s["name"] in only]
    one_process = quick if one_process is None else one_process
    start = time.perf_counter()
    scenes = []
    machine = None
    with tempfile.TemporaryDirectory(prefix="stk-scale-") as tmp:
        zip_path = build_zip(tmp)
        groups = [specs] if one_process else [[s] for s in specs]
        for i, group in enumerate(groups):
            spec = {
                "zip": zip_path,
                "scenes": group,
                "size": plan.size,
                "frames": plan.frames,
                "slow_s": plan.slow_s,
                "techniques": TECHNIQUES,
                "persistent_data": persistent_data,
            }
            got = _run_child(spec, os.path.join(tmp, f"user{i}"), tmp, log, timeout_s)
            machine = machine or got.get("machine")
            scenes += got["scenes"]
            if checkpoint is not None and i + 1 < len(groups):
                checkpoint(_section(plan, machine, scenes, time.perf_counter() - start))
    return _section(plan, machine, scenes, time.perf_counter() - start)


def _section(plan: ScalePlan, machine: dict | None, scenes: list[dict], duration_s: float) -> dict:
    section = {
        "quick": plan.quick,
        "width": plan.size[0],
        "height": plan.size[1],
        "frames": plan.frames,
        "slow_s": plan.slow_s,
        "target_objects": plan.target_objects,
        "target_instances": plan.instances,
        "target_triangles": plan.target_big,
        "techniques": list(TECHNIQUES),
        "persistent_data": plan.persistent_data,
        "machine": machine,
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "scenes": list(scenes),
    }
    section["scaling"] = scaling_rows(section)
    section["targets"] = scale_targets(section)
    section["duration_s"] = duration_s
    section["last_run_s"] = duration_s
    section["scenes_planned"] = len(plan.scenes())
    for scene in section["scenes"]:
        scene.setdefault("date", section["date"])
    return section


def merged(old: dict, new: dict) -> dict:
    """``new`` (a run of some scenes) put into ``old`` (an earlier section of the same plan): its scenes replace
    those of the same name, the others stay; the scaling rows and targets are worked out again."""
    if old.get("quick") != new.get("quick") or (old.get("width"), old.get("height")) != (new["width"], new["height"]):
        return new
    names = {s["name"] for s in new["scenes"]}
    section = dict(old, date=new["date"], machine=new.get("machine") or old.get("machine"))
    kept = [dict(s, date=s.get("date", old.get("date"))) for s in old["scenes"] if s["name"] not in names]
    section["scenes"] = kept + new["scenes"]
    section["duration_s"] = old.get("duration_s", 0.0) + new["duration_s"]  # every run that measured a scene here
    section["last_run_s"] = new.get("last_run_s", new["duration_s"])
    section["scaling"] = scaling_rows(section)
    section["targets"] = scale_targets(section)
    return section


def _run_child(spec: dict, user_dir: str, tmp: str, log, timeout_s: float) -> dict:
    """One child Blender process for ``spec['scenes']``; a child that fails leaves an ``error`` on its scenes."""
    os.makedirs(user_dir, exist_ok=True)
    name = "+".join(s["name"] for s in spec["scenes"])
    spec_path, out_path = os.path.join(user_dir, "spec.json"), os.path.join(user_dir, "out.json")
    with open(spec_path, "w", encoding="utf-8") as fh:
        json.dump(spec, fh)
    env = dict(os.environ, BLENDER_USER_RESOURCES=user_dir)
    cmd = [sys.executable, "-m", "shadow_addon.reference.bench.scale_child", spec_path, out_path]
    tail: list[str] = []
    try:
        proc = subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1
        )
        deadline = time.monotonic() + timeout_s
        for line in proc.stdout:
            line = line.rstrip("\n")
            if line.startswith("scale: "):
                log("  " + line[len("scale: ") :])
            tail = (tail + [line])[-30:]
            if time.monotonic() > deadline:
                proc.kill()
                tail.append(f"killed after {timeout_s:.0f} s")
                break
        rc = proc.wait()
    except OSError as exc:
        rc, tail = -1, [str(exc)]
    got = {"scenes": []}
    if os.path.exists(out_path):  # the child writes after each scene: what it finished is kept
        with open(out_path, encoding="utf-8") as fh:
            got = json.load(fh)
    if rc == 0 and len(got["scenes"]) == len(spec["scenes"]):
        return got
    last = [t for t in tail if t.strip() and not t.startswith("scale: ")][-2:]
    error = f"the child process for {name} failed (exit {rc}): " + " / ".join(last)[-300:]
    log("  " + error)
    got["scenes"] += [dict(s, error=error) for s in spec["scenes"][len(got["scenes"]) :]]
    return got


def _config(scene: dict, label: str) -> dict | None:
    c = (scene.get("configs") or {}).get(label)
    return c if c and c.get("median_ms") else None


def scene_by_role(section: dict, kind: str, count: int) -> dict | None:
    return next((s for s in section["scenes"] if s["kind"] == kind and s["count"] == count), None)


ORBIT_JSON = os.path.join(ROOT, "bench", "orbit.json")
"""What ``scripts/bench_orbit.py`` measured last in the real window (its ``ratios``): the scale section's targets
take the camera-only redraw from it, and the benchmarks page shows its issue-24 figures."""


def attach_orbit(section: dict, path: str = ORBIT_JSON) -> dict:
    """``section`` with the orbit bench's last figures (``path``, when it exists and reads) under ``"orbit"`` and
    its targets worked out again; unchanged without them."""
    try:
        with open(path, encoding="utf-8") as fh:
            orbit = json.load(fh)
    except (OSError, ValueError):
        return section
    if not isinstance(orbit, dict) or not isinstance(orbit.get("ratios"), dict):
        return section
    section = dict(section, orbit=orbit)
    section["targets"] = scale_targets(section)
    return section


def scale_targets(section: dict) -> list[dict]:
    """Issue 23's done-when lines, each ``{"target", "measured", "limit", "higher_is_better", "met"}``; a figure
    this section could not measure (a refused F12, a failed child, the viewport line) has ``measured`` None and
    is not met.  A timed ratio also has ``range``: its lowest and highest value over the single frames (the
    slowest of one side against the fastest of the other), and ``noise_decides``: the limit lies in that range,
    so another run on this machine could say the other thing."""
    checks = []

    def add(target, measured, limit, higher, spread=None):
        met = measured is not None and (measured >= limit if higher else measured <= limit)
        row = {"target": target, "measured": measured, "limit": limit, "higher_is_better": higher, "met": met}
        if measured is not None and spread:
            row["range"] = [min(spread), max(spread)]
            row["noise_decides"] = bool(min(spread) < limit < max(spread))
        checks.append(row)

    def times(c):
        return c.get("times_s") or [c["median_ms"] / 1000]

    def ratio(scene, peer, tech):
        if scene is None:
            return None, None
        p, ours = _config(scene, peer), _config(scene, tech)
        if not (p and ours):
            return None, None
        a, b = times(p), times(ours)
        return p["median_ms"] / ours["median_ms"], (min(a) / max(b), max(a) / min(b))

    roles = [
        (scene_by_role(section, "objects", section["target_objects"]), f"{section['target_objects']} objects", 3.0),
        (
            scene_by_role(section, "instances", section["target_instances"]),
            f"{section['target_instances']} instances",
            3.0,
        ),
        (
            scene_by_role(section, "big", section["target_triangles"]),
            f"{section['target_triangles'] / 1e6:g}M triangles",
            2.0,
        ),
    ]
    for scene, where, wb_limit in roles:
        for tech in section["techniques"]:
            for peer, limit in (("workbench", wb_limit), ("eevee", 10.0)):
                measured, spread = ratio(scene, peer, tech)
                add(f"{where}: {peer} / {tech}", measured, limit, True, spread)
    moved = roles[0][0]
    for tech in section["techniques"]:
        m = ((moved or {}).get("moved") or {}).get(tech) or {}
        warm = _config(moved, tech) if moved else None
        spread = None
        base = m.get("paired_warm_s") or (times(warm) if warm else None)
        if m.get("times_s") and base:
            spread = (min(m["times_s"]) / max(base), max(m["times_s"]) / min(base))
        add(f"{roles[0][1]}: one moved, F12 / warm F12, {tech}", m.get("ratio_to_warm"), 1.3, False, spread)
    field = next((s for s in section["scenes"] if s["kind"] == "field"), None)
    shadow = (field or {}).get("shadow") or {}
    add("49 meshes, 60 m floor, sun: shadow-map mismatch", shadow.get("mismatch"), 0.002, False)
    add("49 meshes, 60 m floor, sun: shadow-map interior mismatch", shadow.get("interior_mismatch"), 0.0001, False)
    cam = ((section.get("orbit") or {}).get("ratios") or {}).get("camera_only") or {}
    if cam.get("measured") is not None:
        where = f"scripts/bench_orbit.py, real window, {section['orbit'].get('date', '?')}"
        add(f"viewport camera-only redraw / bare render ({where})", cam["measured"], 1.2, False, cam.get("rounds"))
    else:
        add("viewport camera-only redraw / bare render (scripts/bench_orbit.py; not measured here)", None, 1.2, False)
    return checks


def scaling_rows(section: dict) -> list[dict]:
    """Per scene and configuration: the warm frame, per object (or instance) and per million triangles, and
    Workbench's and EEVEE's frame over it; plus, per configuration, the slopes (ms per added object over the
    object scenes, ms per added million triangles over the big meshes)."""
    import numpy as np

    rows = []
    for s in section["scenes"]:
        if s["kind"] == "field" or not s.get("configs"):
            continue
        wb, ee = _config(s, "workbench"), _config(s, "eevee")
        for label, c in s["configs"].items():
            if not c.get("median_ms"):
                continue
            ms = c["median_ms"]
            rows.append(
                {
                    "scene": s["name"],
                    "kind": s["kind"],
                    "objects": s.get("objects"),
                    "triangles": s.get("triangles"),
                    "config": label,
                    "frame_ms": ms,
                    "ms_per_object": ms / s["objects"] if s.get("objects") else None,
                    "ms_per_mtriangles": ms / (s["triangles"] / 1e6) if s.get("triangles") else None,
                    "workbench_over": wb["median_ms"] / ms if wb else None,
                    "eevee_over": ee["median_ms"] / ms if ee else None,
                }
            )
    for r in rows:
        r["slope"] = None
    for kind, x_key, scale in (("objects", "objects", 1.0), ("big", "triangles", 1e6)):
        for label in {r["config"] for r in rows if r["kind"] == kind}:
            pts = [(r[x_key] / scale, r["frame_ms"]) for r in rows if r["kind"] == kind and r["config"] == label]
            if len({x for x, _ in pts}) > 1:
                slope = float(np.polyfit(*zip(*pts), 1)[0])
                for r in rows:
                    if r["kind"] == kind and r["config"] == label:
                        r["slope"] = slope
    return rows


# ----------------------------------------------------------------------------------------------------------------
# The child: a fresh Blender with the add-on installed; builds each scene and times F12
