"""The shadow-map technique: a frame as a sequence of named steps over one :class:`MapFrame`.

:meth:`ShadowMap.run` sizes the maps (:meth:`~ShadowMap._size_maps`), plans the slots and the
face culling (:meth:`~ShadowMap._plan_layers`, numpy: :mod:`.slots`, :mod:`.caps`), draws the
depth maps unless nothing they depend on changed (:meth:`~ShadowMap._draw_depth`), fills the
uniform blocks (:meth:`~ShadowMap._upload_slots`), runs the visibility pass
(:meth:`~ShadowMap._draw_visibility`: every light in one draw per six, or one draw per light) and
reports (:meth:`~ShadowMap._report`).  What one step hands the next lives on the frame, not in
locals or closures.
"""

from __future__ import annotations

from collections import Counter, OrderedDict
from dataclasses import dataclass, field

import bpy  # noqa: F401  (Blender first: gpu and bmesh exist only once it is loaded)
import gpu
import numpy as np

from ...core import gpu_util
from ...core.lightshape import penumbra_pixels
from ..technique import Technique, TechniqueResult
from .caps import caps_facing, face_culling, hole_caps, merged_caps
from .draw import caps_show, changed_rects, dirty_rect, draw_slot, in_frustum
from .enclosure import enclosing, outside_lights
from .iface import shadow_block, slot_frame_bytes, visibility_push_constants
from .memo import PlanMemo, SlotMemo, caster_indices, casters_of, plan_key
from .settings import SETTINGS, margin_texels
from .shaders import copy_shader, depth_shader, fused_visibility_shader, visibility_shader
from .slots import (
    MAX_SLOTS,
    light_casters,
    light_size,
    plan_slots,
    screen_map_size,
    shadow_footprint,
    support_points,
    union_rect,
    world_support,
)
from .targets import Targets

PARTIAL_SHARE = 0.5
"""A slot whose changed casters span at most this share of its map redraws only their rectangle, else all of it."""


def bmesh_convex_hull(pts: np.ndarray) -> np.ndarray:
    """Indices of the vertices of the convex hull of ``pts`` (``bmesh``'s), for :func:`.slots.support_points`."""
    import bmesh

    bm = bmesh.new()
    try:
        for p in pts.tolist():
            bm.verts.new(p)
        bm.verts.index_update()
        out = bmesh.ops.convex_hull(bm, input=list(bm.verts))
        return np.array(sorted({v.index for v in out["geom"] if isinstance(v, bmesh.types.BMVert)}), np.int64)
    finally:
        bm.free()


@dataclass
class MapFrame:
    """What one frame's steps share: the inputs, then what each step leaves for the next."""

    ctx: object
    settings: dict
    info: dict = field(default_factory=lambda: {"warnings": []})
    world: dict | None = None  # world_support of the scene
    size: int = 0  # texels across a layer of the depth array
    layouts: list = field(default_factory=list)
    slots: list = field(default_factory=list)  # per light: [Slot | None, ...]
    casters: list = field(default_factory=list)  # per light: the objects that cast its shadows
    n_layers: int = 0
    depth_tex: object = None
    depth_fbs: list = field(default_factory=list)
    batches: dict = field(default_factory=dict)  # id(obj) -> (batch, chunk bounds, triangles)
    culling: list = field(default_factory=list)  # per light, per caster: FRONT, BACK or NONE
    reused: bool = False
    shadow_ubo: object = None
    frames: np.ndarray | None = None  # SlotFrameBlock record of the one-pass shader (footprints to fill)
    vis_tex: object = None
    vis_fbs: list = field(default_factory=list)
    footprints: list | None = None
    scratch_bytes: int = 0
    enclosure: object = None  # the closed caster the camera sees from inside (see .enclosure)
    dark: list = field(default_factory=list)  # lights that light nothing the camera sees
    plan: dict = field(default_factory=dict)  # the plan kept for the next frame (see .memo), being filled
    plan_hit: bool = False  # the plan is the last frame's: nothing it depends on changed
    layer_slots: dict = field(default_factory=dict)  # layer -> its Slot (for the depth pass)
    pcf: set = field(default_factory=set)  # pcss: lights filtered with PCF, their penumbra under pcf_below pixels

    @property
    def scene(self):
        return self.ctx.scene


class ShadowMap(Targets, Technique):
    """Shadow maps for sun, spot and point lights (see the package docstring)."""

    name = "shadow-map"
    kind = "shadow"
    label = "Shadow Map"
    description = "Depth maps per light, filtered: fast, approximate (acne, peter-panning, aliasing)"
    SETTINGS = SETTINGS

    def __init__(self, renderer):
        super().__init__(renderer)
        self._depth = None  # (size, layers, texture, [framebuffers])
        self._vis = OrderedDict()  # (width, height, layers) -> (texture, [framebuffers]), most recent last
        self._fused = {}  # (width, height, layers) -> [(first, count, framebuffer, [scratch textures])]
        self._slot_ubo = gpu_util.KeptUniformBuf()  # the slots' block
        self._slot_frame_ubo = gpu_util.KeptUniformBuf()  # the slot frames of the fused visibility pass
        self._drawn = {}  # layer -> (what its map depends on, drawn with every face), see _slot_keys
        self.counters = {
            "depth_arrays_built": 0,
            "visibility_arrays_built": 0,
            "depth_passes": 0,
            "depth_reused": 0,
            "depth_redrawn": 0,
            "depth_slots_reused": 0,
            "depth_slots_partial": 0,
            "plans_made": 0,
            "plans_reused": 0,
        }
        self._memo = PlanMemo()  # the last frame's map sizes, slots, casters and footprints (.memo)
        self._slot_memo = SlotMemo()  # each light's slots of the last plan (a plan made again for a moved view)
        self._cap_target = None  # (size, R8 texture, {layer: framebuffer}) of the hole check

    # -- per-mesh caches ----------------------------------------------------------------------------
    def support(self, mesh):
        """:func:`.slots.support_points` of a mesh, cached in the renderer's resources by content."""
        return self.renderer.resources.cache(
            "shadow_map_support", mesh.key, lambda: support_points(mesh, bmesh_convex_hull)
        )

    def _caps(self, mesh):
        """:func:`.caps.hole_caps` of a mesh, once per mesh content (``None``: its back faces are never culled);
        a merged bucket's from its members' (:func:`.caps.merged_caps`)."""
        members = mesh.__dict__.get("members")
        make = (lambda: [merged_caps(members, self._caps)]) if members is not None else (lambda: [hole_caps(mesh)])
        return self.renderer.resources.cache("shadow_map_caps", mesh.key, make)[0]

    def plan(self, scene, settings: dict, world: dict | None = None, view=None) -> tuple[list, list, list]:
        """Slots of every light: ``(layouts, slots_per_light, casters_per_light)`` (numpy only).

        ``world`` is :func:`.slots.world_support` of the scene (computed here if not given); the
        ``view`` lets a sun over a large scene take cascades."""
        world = world_support(scene, self.support) if world is None else world
        return plan_slots(scene, settings, world, view, self._slot_memo)

    @staticmethod
    def light_size(settings: dict, index: int) -> int:
        """Map resolution of light ``index``: its ``light_sizes`` entry, else ``size``."""
        return light_size(settings, index)

    # -- the frame ----------------------------------------------------------------------------------
    def run(self, ctx, settings: dict) -> TechniqueResult:
        f = MapFrame(ctx, settings)
        if not f.scene.lights:
            f.info.update(layers=0, map_size=settings["size"])
            return TechniqueResult(visibility=None, info=f.info)
        self._size_maps(f)
        self._plan_layers(f)
        self._draw_depth(f)
        self._upload_slots(f)
        self._find_enclosure(f)
        self._draw_visibility(f)
        self._report(f)
        return TechniqueResult(visibility=f.vis_tex, info=f.info)

    def _size_maps(self, f: MapFrame) -> None:
        """Each light's map size (screen-matched where asked, clamped to the GPU's limit) and the array's;
        the last frame's when nothing the plan depends on changed (:mod:`.memo`)."""
        scene, warnings = f.scene, f.info["warnings"]
        key = plan_key(scene, f.settings, f.ctx.view)
        saved = self._memo.lookup(key)
        if saved is not None and "layouts" in saved:  # a complete plan of the same inputs
            f.settings, f.size, f.plan, f.plan_hit = saved["settings"], saved["size"], saved, True
            warnings.extend(saved["warnings"])
            self.counters["plans_reused"] += 1
            return
        f.plan = self._memo.start(key)
        self.counters["plans_made"] += 1
        gpu_max = int(gpu.capabilities.max_texture_size_get())
        if len(f.settings.get("light_sizes") or []) > len(scene.lights):
            warnings.append("shadow-map: more light_sizes than lights; the extra ones are ignored")
        f.world = world_support(scene, self.support)
        if f.settings["resolution"] == "screen":
            # each light without its own light_sizes entry: the size its casters need on this view
            given = list(f.settings.get("light_sizes") or [])
            sizes = [
                given[i]
                if i < len(given) and given[i] is not None
                else screen_map_size(scene, f.ctx.view, light_casters(scene, light), f.settings["size"], f.world)
                for i, light in enumerate(scene.lights)
            ]
            f.settings = dict(f.settings, light_sizes=sizes)
        wanted = max(light_size(f.settings, i) for i in range(len(scene.lights)))
        if wanted > gpu_max:
            warnings.append(f"shadow-map size {wanted} exceeds the GPU limit: clamped to {gpu_max}")
            f.settings = dict(f.settings, size_limit=gpu_max)
        f.size = min(wanted, gpu_max)
        f.plan.update(settings=f.settings, size=f.size, warnings=list(warnings))

    def _plan_layers(self, f: MapFrame) -> None:
        """The slots, the depth array that holds them, the caster batches and the face culling."""
        if f.plan_hit:
            f.layouts, f.slots = f.plan["layouts"], f.plan["slots"]
            f.casters = casters_of(f.scene, f.plan["casters"])
        else:
            f.layouts, f.slots, f.casters = self.plan(f.scene, f.settings, f.world, f.ctx.view)
            f.plan.update(layouts=f.layouts, slots=f.slots, casters=caster_indices(f.scene, f.casters))
        f.n_layers = sum(s is not None for ls in f.slots for s in ls)
        max_layers = int(gpu.capabilities.max_texture_layers_get())
        if f.n_layers > min(MAX_SLOTS, max_layers):
            raise ValueError(
                f"these lights need {f.n_layers} shadow-map layers, more than the {min(MAX_SLOTS, max_layers)} "
                "supported: use fewer point lights"
            )
        f.depth_tex, f.depth_fbs = self._depth_array(f.size, max(f.n_layers, 1))
        dsh = depth_shader()
        f.batches = {id(o): self._caster_batch(dsh, o.mesh) for objs in f.casters for o in objs}
        f.culling = face_culling(f.scene.lights, f.casters, f.settings, self._caps)
        for li, layout in enumerate(f.layouts):  # maps from points off the light's centre: every face
            if layout == "samples":
                f.culling[li] = ["NONE" if mode == "BACK" else mode for mode in f.culling[li]]

    def _slot_keys(self, f: MapFrame) -> dict:
        """Per layer, what its map depends on: the slot, the array and the casters its frustum can hold
        (:func:`.draw.in_frustum`: mesh content, placements, cut-out materials, face culling), with those
        casters by their entry (for :meth:`_partial_rects`)."""
        keys = {}
        for li, (ls, objs) in enumerate(zip(f.slots, f.casters)):
            entries = [(o.mesh.key, o.placements().tobytes(), _cutout_key(o), m) for o, m in zip(objs, f.culling[li])]
            for s in ls:
                if s is None:
                    continue
                held = in_frustum(objs, s.view_proj) if objs else np.zeros(0, bool)
                key = (
                    (id(f.depth_tex), f.size, s.resolution, s.view_proj.tobytes(), s.near, s.far),
                    tuple(e for e, h in zip(entries, held) if h),
                )
                keys[s.layer] = (key, {e: o for e, o, h in zip(entries, objs, held) if h})
        return keys

    def _partial_rects(self, f: MapFrame, keys: dict, old: dict, stale: set) -> dict:
        """Per stale layer whose slot is unchanged (only casters moved, came, went or changed culling), the pixel
        rectangle that holds where the parts that changed were and are (:func:`.draw.changed_rects`: a merged
        bucket's members, not the whole bucket), when it covers at most ``PARTIAL_SHARE`` of the slot: only
        that rectangle is redrawn."""
        out = {}
        for layer in stale:
            if layer not in old or old[layer][0][0] != keys[layer][0][0]:
                continue
            (_, was), held_was = old[layer][0], old[layer][2]
            (_, now), held_now = keys[layer]
            gone, came = Counter(was) - Counter(now), Counter(now) - Counter(was)
            s = f.layer_slots[layer]
            rects = changed_rects([(held_was[e], e) for e in gone], [(held_now[e], e) for e in came], s.view_proj)
            rect = dirty_rect(rects, s, f.size)
            if rect is not None and rect[2] * rect[3] <= PARTIAL_SHARE * s.resolution**2:
                out[layer] = rect
        return out

    def _draw_depth(self, f: MapFrame) -> None:
        """The depth passes: only the slots whose map would come out different from the one it holds (a moved
        caster redraws the slots that held it or hold it now, in those only the rectangle it was or is in;
        an unchanged frame draws none)."""
        keys = self._slot_keys(f)
        old = self._drawn if f.settings["reuse_depth"] else {}
        stale = {layer for layer, (key, _) in keys.items() if old.get(layer, (None,))[0] != key}
        self.counters["depth_slots_reused"] += len(keys) - len(stale)
        f.reused = not stale
        if f.reused:
            self.counters["depth_reused"] += 1
        else:
            f.layer_slots = {s.layer: s for ls in f.slots for s in ls if s is not None}
            partial = self._partial_rects(f, keys, old, stale)
            self.counters["depth_slots_partial"] += len(partial)
            with f.ctx.timer.section("sm_depth", f.depth_fbs[0], depth=True):
                drawn = self._depth_pass(f, stale, partial, {k: v[1] for k, v in old.items()})
            self.counters["depth_passes"] += 1
            old = {layer: v for layer, v in old.items() if layer in keys and layer not in stale}
            self._drawn = {**old, **{layer: (keys[layer][0], drawn[layer], keys[layer][1]) for layer in stale}}
        # per light the culling its maps were drawn with: every face where any of its maps needed them
        for li, ls in enumerate(f.slots):
            if any(s is not None and self._drawn[s.layer][1] for s in ls):
                f.culling[li] = ["NONE" if mode == "BACK" else mode for mode in f.culling[li]]

    def _depth_pass(self, f: MapFrame, layers: set, partial: dict, every_face_was: dict) -> dict:
        """Draw the maps of the slots in ``layers`` (those in ``partial`` only in its pixel rectangle, with the
        culling the rest of their map was drawn with: ``every_face_was``); returns, per layer, whether it
        was drawn with every face.

        A map drawn with some caster's back faces culled is checked when that caster has caps
        facing the light (see :func:`.caps.hole_caps`): the caps are drawn against the map, and when
        any of them is nearer than what the map stored, the map is drawn again with every face."""
        dsh, chunks = depth_shader(), f.settings["depth_culling"]
        dsh.bind()
        checks, every_face = [], {}
        for li, (ls, objs, modes) in enumerate(zip(f.slots, f.casters, f.culling)):
            none = ["NONE" if mode == "BACK" else mode for mode in modes]
            for s in ls:
                if s is None or s.layer not in layers:
                    continue
                every_face[s.layer] = all_faces = bool(s.layer in partial and every_face_was.get(s.layer))
                fb, res = f.depth_fbs[s.layer], self.renderer.resources
                draw_slot(dsh, s, objs, none if all_faces else modes, f.batches, fb, f.size, chunks, res,
                          partial.get(s.layer))  # fmt: skip
                if all_faces:
                    continue
                light = f.scene.lights[li]
                back = [o for o, mode in zip(objs, modes) if mode == "BACK"]
                caps = [caps_facing(light, o, c) for o in back if len(c := self._caps(o.mesh))]  # (closed: none)
                caps = [c for c in caps if len(c)]
                if caps:
                    checks.append((li, s, np.concatenate(caps)))
        for li, s, caps in checks:
            if caps_show(dsh, s, caps, f.size, self._cap_framebuffer(f.size, s.layer)):
                none = ["NONE" if mode == "BACK" else mode for mode in f.culling[li]]
                dsh.bind()
                fb = f.depth_fbs[s.layer]
                draw_slot(dsh, s, f.casters[li], none, f.batches, fb, f.size, chunks, self.renderer.resources)
                every_face[s.layer] = True
                self.counters["depth_redrawn"] += 1
        return every_face

    def _upload_slots(self, f: MapFrame) -> None:
        """The slot uniform block (ShadowBlock) and the slots' frames for the one-pass shader."""
        block, f.frames = shadow_block(f.layouts, f.slots, f.size)
        f.shadow_ubo = self._slot_ubo.get(block.tobytes())

    def _find_enclosure(self, f: MapFrame) -> None:
        """A camera inside a closed caster sees nothing a light outside it lights (:mod:`.enclosure`):
        those lights' layers are written 0, not looked up (the maps' bias would leak specks of light)."""
        f.enclosure, suspect = enclosing(f.scene, f.ctx.view)
        f.dark = outside_lights(f.scene.lights, f.enclosure)
        if suspect is not None:
            f.info["warnings"].append(
                f"shadow-map: the camera is inside the closed mesh {suspect.name!r} and its near plane cuts the "
                "surface: shadows there may leak specks of light (shadow volumes are exact)"
            )

    def _draw_visibility(self, f: MapFrame) -> None:
        """The visibility pass: every light in one draw (6 per draw), or one draw per light."""
        width, height = f.ctx.view.width, f.ctx.view.height
        f.pcf = self._pcf_lights(f)
        f.vis_tex, f.vis_fbs = self._visibility_array(width, height, len(f.scene.lights))
        with f.ctx.timer.section("sm_visibility", f.vis_fbs[-1]):
            if f.settings["one_pass"]:
                self._visibility_one_pass(f, width, height)
            else:
                self._visibility_per_light(f, width, height)
            for li in f.dark:  # lit by nothing the camera sees
                with f.vis_fbs[li].bind():
                    f.vis_fbs[li].clear(color=(0.0, 0.0, 0.0, 0.0))

    @staticmethod
    def _pcf_lights(f: MapFrame) -> set:
        """pcss: the lights whose penumbra is under ``pcf_below`` pixels on screen (a bound:
        :func:`~shadow_addon.core.lightshape.penumbra_pixels`), filtered with PCF instead: the blocker search and
        penumbra estimate would widen nothing the kernel does not cover already (on llvmpipe PCF takes a sixth of
        PCSS's time: 18 against 115 ms for a sun over 2,000 objects at 640x360)."""
        below = f.settings.get("pcf_below", 0.0)
        if f.settings["filter"] != "pcss" or below <= 0.0:
            return set()
        lo, hi = f.scene.world_bounds(include_floor=True, exact=False)  # a bound: the boxes are enough
        return {
            li
            for li, light in enumerate(f.scene.lights)
            if f.layouts[li] != "samples" and penumbra_pixels(light, lo, hi, f.ctx.view) < below
        }

    def _bind_visibility(self, f: MapFrame, vsh) -> None:
        vsh.bind()
        vsh.uniform_block("light_data", f.ctx.light_ubo)
        vsh.uniform_block("shadow_data", f.shadow_ubo)
        gbuffer = f.ctx.gbuffer
        samplers = {"g_position": gbuffer.position, "g_normal": gbuffer.normal, "shadow_depth": f.depth_tex}
        for name, tex in samplers.items():
            vsh.uniform_sampler(name, tex)

    def _visibility_per_light(self, f: MapFrame, width: int, height: int) -> None:
        """The original path: one full-screen draw per light into its layer."""
        vsh = visibility_shader(f.settings["filter"])
        self._bind_visibility(f, vsh)
        pcs = visibility_push_constants(f.settings["filter"])
        for li, fb in enumerate(f.vis_fbs):
            values = pcs.values(f.settings, light_index=li, map_size=f.size, pcf_lights=int(li in f.pcf))
            gpu_util.set_push_constants(vsh, pcs, values)
            gpu_util.draw_fullscreen(vsh, fb, (width, height))

    def _footprints(self, f: MapFrame) -> list:
        """Per light its shadow footprint on screen (:func:`.slots.shadow_footprint`), None without scissor;
        ``(0, 0, 0, 0)`` for a light that lights nothing the camera sees (written 0 after the draw)."""
        if not f.settings["scissor"]:
            return [None] * len(f.scene.lights)
        if "rects" not in f.plan:
            f.plan["rects"] = self._light_footprints(f)
        return [(0, 0, 0, 0) if li in f.dark else rect for li, rect in enumerate(f.plan["rects"])]

    def _light_footprints(self, f: MapFrame) -> list:
        reach = margin_texels(f.settings["filter"]) + f.settings["normal_offset"] + 2.0
        if f.world is None:
            f.world = world_support(f.scene, self.support)
        out = []
        for li, light in enumerate(f.scene.lights):
            if f.layouts[li] != "samples":
                out.append(shadow_footprint(light, f.casters[li], f.slots[li], f.scene, f.ctx.view, reach, f.world))
                continue
            # a light sampled by maps from points of its shape: the union of the points' footprints
            rects = [
                shadow_footprint(s.sample, f.casters[li], [s], f.scene, f.ctx.view, reach, f.world) for s in f.slots[li]
            ]
            out.append(union_rect(rects, f.ctx.view.width, f.ctx.view.height))
        return out

    def _visibility_one_pass(self, f: MapFrame, width: int, height: int) -> None:
        """Up to six lights per draw, each draw limited to its lights' footprints (lit outside)."""
        pcs = visibility_push_constants(f.settings["filter"], one_pass=True)
        rects = self._footprints(f)
        frame_ubo = self._slot_frame_ubo.get(slot_frame_bytes(f.frames, rects, width, height))
        f.footprints = []
        for first, count, fb, scratch in self._fused_targets(width, height, len(f.scene.lights)):
            rect = union_rect(rects[first : first + count], width, height)
            f.footprints.append(rect)
            if rect is not None:  # outside the footprint every light of the draw reads lit
                with fb.bind():
                    fb.clear(color=(1.0, 1.0, 1.0, 1.0))
                if rect[2] == 0 or rect[3] == 0:
                    for k in range(len(scratch)):
                        with f.vis_fbs[first + 1 + k].bind():
                            f.vis_fbs[first + 1 + k].clear(color=(1.0, 1.0, 1.0, 1.0))
                    continue
            mask = sum(1 << (li - first) for li in f.pcf if first <= li < first + count)
            sampled = any(layout == "samples" for layout in f.layouts[first : first + count])
            vsh = fused_visibility_shader(f.settings["filter"], count, mask, sampled)
            self._bind_visibility(f, vsh)
            vsh.uniform_block("slot_frames", frame_ubo)
            gpu_util.set_push_constants(vsh, pcs, pcs.values(f.settings, light_first=first, map_size=f.size))
            gpu_util.draw_fullscreen(vsh, fb, (width, height), scissor=rect)
            if scratch:
                csh = copy_shader()
                csh.bind()
                for k, image in enumerate(scratch):
                    csh.uniform_sampler("source", image)
                    gpu_util.draw_fullscreen(csh, f.vis_fbs[first + 1 + k], (width, height))
            f.scratch_bytes += sum(gpu_util.texture_bytes(t) for t in scratch)

    def _report(self, f: MapFrame) -> None:
        """The sidecar's figures and warnings."""
        scene, settings = f.scene, f.settings
        open_casters = [o for objs in f.casters for o in objs if not o.is_floor and not o.mesh.report.closed]
        if settings["cull_front"] and open_casters:
            f.info["warnings"].append(
                "shadow-map: front-face culling applies to closed meshes only; open ones cull none"
            )
        depth_bytes = gpu_util.texture_bytes(f.depth_tex, max(f.n_layers, 1))
        visibility_bytes = gpu_util.texture_bytes(f.vis_tex, len(scene.lights))
        f.info.update(
            layers=f.n_layers,
            map_size=f.size,
            layouts=f.layouts,
            depth_bytes=depth_bytes,
            visibility_bytes=visibility_bytes,
            gpu_bytes=depth_bytes + visibility_bytes + f.scratch_bytes,
            depth_reused=bool(f.reused),
            face_culling=f.culling,
            light_sizes=[light_size(settings, i) for i in range(len(scene.lights))],
            footprints=f.footprints if settings["one_pass"] else None,
            texel_world=[[None if s is None else round(s.texel_at_casters, 6) for s in ls] for ls in f.slots],
            camera_inside=None if f.enclosure is None else f.enclosure.name,
            dark_lights=f.dark,
            pcf_lights=sorted(f.pcf),
        )


def _cutout_key(o):
    """What a cut-out caster's depth also depends on: its materials' opacity (None for other casters)."""
    if not o.shadow_cutout:
        return None
    return tuple(
        (m.blend, m.alpha, m.alpha_image.key if m.alpha_image is not None else None)
        for m in o.materials
        if m is not None
    )
