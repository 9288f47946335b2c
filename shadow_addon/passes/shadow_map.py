"""Shadow maps: one depth texture array for every light, filtered lookups from the G-buffer.

Per frame:

1. **Light slots** (numpy, :func:`light_slots`).  A sun gets one orthographic slot, fitted
   tightly around the shadow casters as seen along its direction; a spot light (cone up to
   120 degrees) one perspective slot whose window is the cone narrowed to the casters; a
   point light (or a wider spot) up to six cube faces, each narrowed to the casters it sees,
   and faces that see no caster get no layer at all.  Every window is square and padded by
   the filter's reach, so a kernel never runs off the map next to a caster.  The floor of
   the scene is a caster only for a light below its plane (a plane cannot shadow anything
   on the side the light is on), so it costs no texels and can have no acne.
2. **Depth pass**: one ``DEPTH_COMPONENT32F`` 2D texture array, one framebuffer per layer;
   the casters are drawn into each slot storing *linear* distance along the slot axis
   (uniform precision from near to far).  Optional front-face culling for closed meshes.
   When nothing the maps depend on changed since the last frame the pass is skipped.
3. **Visibility pass**: one full-screen draw per light reads the G-buffer position and normal
   and writes one layer of an ``R16F`` texture array (1 = lit), the technique's result.
   Filters: ``hard``, ``pcf`` (N x N), ``poisson`` (rotated Poisson disc) and ``pcss``
   (soft shadows from the light's ``radius``).  Bias: normal offset, an exact receiver-plane
   depth per tap, and a constant + slope-scaled remainder, all measured in texels of the map
   at the receiver (see ``gpu_shaders/shadow_map/visibility_frag.glsl``).

GPU resources: the depth and visibility arrays and their framebuffers live on this
technique instance (rebuilt only when size or layer count change), caster batches in the
renderer's :class:`~shadow_addon.core.resources.Resources` keyed by mesh content.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import gpu
import mathutils
import numpy as np

from ..core import compat, gpu_util
from ..core.settings import Setting
from ..core.view import look_at, orthographic
from .technique import Technique, TechniqueResult

FILTERS = ("hard", "pcf", "poisson", "pcss")
FILTER_CODE = {name: i for i, name in enumerate(FILTERS)}
MIN_SIZE, MAX_SIZE = 512, 8192
MAX_KERNEL = 15
MAX_SLOTS = 128
"""Shadow-map layers one frame may use (the slot uniform block is sized for this many)."""
CUBE_SPOT_ANGLE = math.radians(120.0)
"""Spot cones wider than this use cube faces like a point light (one frustum would smear texels)."""
PCSS_MAX_RADIUS = 64
"""Texels a PCSS search or filter may reach (the shader gets it as a define of the same name).

64 lets a 2048 map draw the penumbra of a light of 0.3 bounding radii (16, the earlier reach,
cut penumbrae to a quarter to a half of their width: penumbra MAE 0.13-0.19 against 0.05-0.09)."""
LAYOUT_CODE = {"single": 0, "cube": 1}
"""How a light's slots are laid out, as ``LightSlots.slot_layout`` stores it (shader: LAYOUT_* defines)."""
NEAR_EPS = 1e-3
"""Closest a caster may come to a light before a slot stops narrowing its window (bounding radii)."""
VISIBILITY_ARRAYS_KEPT = 4
"""Visibility arrays kept for different frame sizes (viewports of several sizes redraw in turn)."""
DEPTH_PAD = 0.01
"""Share of the depth range added before near and after far."""

# cube faces in the shader's order +X, -X, +Y, -Y, +Z, -Z, with an up vector each
CUBE_FACES = (
    ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ((-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
)

SLOT_FLOATS = 28  # mat4 view_proj, vec4 axis, 4 floats of depth range and layer, 4 of texel size
SLOT_BLOCK_GLSL = f"""
#define MAX_SLOTS {MAX_SLOTS}
struct SlotData {{
  mat4 view_proj;        /* world -> clip of this slot's whole layer */
  vec4 axis;             /* distance along the slot axis: dot(axis.xyz, p) + axis.w */
  float near;            /* distance stored as depth 0 */
  float inv_range;       /* 1 / (far - near): the far distance stores depth 1 */
  float perspective;     /* 1 perspective (spot, cube face), 0 orthographic (sun) */
  float layer;           /* layer of the depth array */
  float texel_const;     /* world size of a texel: texel_const + texel_per_dist * distance */
  float texel_per_dist;
  float _pad0;
  float _pad1;
}};
struct LightSlots {{
  ivec4 faces_xy;        /* slots of the +X -X +Y -Y cube faces; a single slot is faces_xy.x (-1 = none) */
  ivec2 faces_z;         /* slots of the +Z -Z cube faces (-1 = none) */
  int slot_layout;       /* LAYOUT_SINGLE or LAYOUT_CUBE */
  int _pad;
}};
struct ShadowBlock {{
  SlotData slots[MAX_SLOTS];
  LightSlots lights[MAX_LIGHTS];
}};
"""


def frustum(left, right, bottom, top, near, far) -> np.ndarray:
    """OpenGL off-centre perspective projection (``glFrustum``), window given at ``near``."""
    m = np.zeros((4, 4))
    m[0, 0] = 2.0 * near / (right - left)
    m[1, 1] = 2.0 * near / (top - bottom)
    m[0, 2] = (right + left) / (right - left)
    m[1, 2] = (top + bottom) / (top - bottom)
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


@dataclass
class Slot:
    """One shadow-map layer's view of the scene from a light."""

    view: np.ndarray  # world -> light view (looks down -Z)
    proj: np.ndarray  # light view -> clip
    near: float  # linear depth range along the axis
    far: float
    perspective: bool
    texel_const: float  # world size of one texel: texel_const + texel_per_dist * distance
    texel_per_dist: float
    face: int = 0
    layer: int = -1
    resolution: int = 0  # texels across the window (the light's own size; <= the array's)
    texel_at_casters: float = 0.0  # world size of a texel at the casters' mean distance (a report figure)

    @property
    def view_proj(self) -> np.ndarray:
        """World -> clip of the slot's own ``resolution``^2 viewport (what the depth pass draws with)."""
        return self.proj @ self.view

    def lookup_matrix(self, array_size: int) -> np.ndarray:
        """World -> clip of the whole layer, whose ``viewport`` square the slot's depth pass drew into.

        Clip x in [-1, 1] lands on texels [o, o + resolution] of the layer, so the layer's x is
        ``k x + c`` with k = resolution / size and c = (2 o + resolution) / size - 1 (0 when the
        square is exactly centred; not when size - resolution is odd)."""
        o = self.viewport(array_size)[0]
        k = self.resolution / array_size
        c = (2.0 * o + self.resolution) / array_size - 1.0
        m = np.diag([k, k, 1.0, 1.0])
        m[0, 3] = m[1, 3] = c  # times w: exact for perspective views too
        return m @ self.view_proj

    def viewport(self, array_size: int) -> tuple[int, int, int, int]:
        o = (array_size - self.resolution) // 2
        return (o, o, self.resolution, self.resolution)

    @property
    def axis(self) -> np.ndarray:
        """(a, w) with distance along the axis = a . p + w (the view's -Z row)."""
        return -self.view[2]


def _square_window(lo: np.ndarray, hi: np.ndarray, margin_texels: int, size: int) -> tuple[float, float, float]:
    """Centre and half-width of a square window around ``lo..hi`` padded by ``margin_texels`` texels."""
    cx, cy = (lo + hi) / 2.0
    half = max(float(np.max(hi - lo)) / 2.0, 1e-9)
    half *= size / (size - 2.0 * margin_texels)
    return float(cx), float(cy), half


def _perspective_slot(eye, forward, up, points, far, limit, margin, size, radius, face=0) -> Slot | None:
    """A perspective slot from ``eye`` along ``forward``, its window ``[-limit, limit]^2`` (tangent
    units) narrowed to the casters ``points``; ``None`` when no caster is inside the window."""
    view = look_at(eye, eye + np.asarray(forward), up)
    v = points @ view[:3, :3].T + view[:3, 3]
    dist = -v[:, 2]
    eps = NEAR_EPS * radius
    front = dist > eps
    if not np.any(front):
        return None
    if np.all(front):
        tan = v[:, :2] / dist[:, None]
        lo = np.maximum(tan.min(axis=0), -limit)
        hi = np.minimum(tan.max(axis=0), limit)
        if np.any(lo > hi):
            return None
        near = float(dist.min()) * (1.0 - DEPTH_PAD)
    else:  # casters around the light: the whole window, near the light
        lo, hi = np.array([-limit, -limit]), np.array([limit, limit])
        near = eps
    cx, cy, half = _square_window(lo, hi, margin, size)
    far = max(far, float(dist.max())) * (1.0 + DEPTH_PAD) + eps
    proj = frustum((cx - half) * near, (cx + half) * near, (cy - half) * near, (cy + half) * near, near, far)
    per_dist = 2.0 * half / size
    at = per_dist * float(dist[front].mean())
    return Slot(view, proj, near, far, True, 0.0, per_dist, face=face, resolution=size, texel_at_casters=at)


def light_slots(light, casters: np.ndarray, receivers: np.ndarray, size: int, margin: int, radius: float) -> tuple:
    """The slots of one light: ``(layout, [Slot | None, ...])``.

    ``casters`` are world points whose hull holds every shadow caster (mesh vertices),
    ``receivers`` the corners of the whole scene's bounds (they only extend the far plane).
    ``layout`` is ``"single"`` (one slot) or ``"cube"`` (six faces, ``None`` where empty).
    """
    if len(casters) == 0:
        return ("single", [None])
    if light.type == "sun":
        d = light.direction
        centre = casters.mean(axis=0)
        view = look_at(centre, centre + d)
        v = casters @ view[:3, :3].T + view[:3, 3]
        r = receivers @ view[:3, :3].T + view[:3, 3]
        lo, hi = v[:, :2].min(axis=0), v[:, :2].max(axis=0)
        cx, cy, half = _square_window(lo, hi, margin, size)
        near = float((-v[:, 2]).min())
        far = float(max((-v[:, 2]).max(), (-r[:, 2]).max()))
        pad = DEPTH_PAD * (far - near) + 1e-4 * radius
        near, far = near - pad, far + pad
        proj = orthographic(cx - half, cx + half, cy - half, cy + half, near, far)
        texel = 2.0 * half / size
        return ("single", [Slot(view, proj, near, far, False, texel, 0.0, resolution=size, texel_at_casters=texel)])
    far = float(np.linalg.norm(receivers - light.position, axis=1).max())
    if light.type == "spot" and light.spot_angle <= CUBE_SPOT_ANGLE:
        limit = max(math.tan(light.spot_angle / 2.0), 1e-5)
        d = light.direction
        up = (0.0, 0.0, 1.0) if abs(d[2]) < 0.99 else (0.0, 1.0, 0.0)
        slot = _perspective_slot(light.position, d, up, casters, far, limit, margin, size, radius)
        return ("single", [slot])
    faces = []
    for i, (forward, up) in enumerate(CUBE_FACES):
        faces.append(_perspective_slot(light.position, forward, up, casters, far, 1.0, margin, size, radius, face=i))
    return ("cube", faces)


def light_below_plane(light, obj) -> bool:
    """Whether ``light`` is on the back side of a planar object (the floor), so the plane can occlude."""
    normal = obj.matrix[:3, :3] @ np.array([0.0, 0.0, 1.0])
    origin = obj.matrix[:3, 3]
    if light.type == "sun":
        return float(np.dot(-light.direction, normal)) < 0.0
    return float(np.dot(light.position - origin, normal)) < 0.0


DEPTH_PUSH_CONSTANTS = (
    ("MAT4", "mvp"),  # raw mesh coordinates -> clip of the slot (model matrix included)
    ("VEC4", "axis"),  # distance along the slot axis of a raw mesh point: dot(xyz, p) + w
    ("FLOAT", "depth_near"),  # slot distance stored as depth 0
    ("FLOAT", "depth_inv_range"),  # 1 / (far - near): the slot's far distance stores 1
)
"""The depth pass's per-caster settings, one push constant each."""


def depth_shader() -> gpu.types.GPUShader:
    def build():
        info = gpu.types.GPUShaderCreateInfo()
        for pc in DEPTH_PUSH_CONSTANTS:
            info.push_constant(*pc)
        info.vertex_in(0, "VEC3", "pos")
        info.vertex_out(gpu_util.interface("sm_depth_iface", ("smooth", "FLOAT", "lin_depth")))
        compat.depth_write(info, "ANY")
        info.fragment_out(0, "VEC4", "out_unused")
        info.vertex_source(gpu_util.shader_source("shadow_map/depth_vert.glsl"))
        info.fragment_source(gpu_util.shader_source("shadow_map/depth_frag.glsl"))
        return info

    return gpu_util.cached_shader("shadow_map_depth", build)


VISIBILITY_PUSH_CONSTANTS = (
    ("INT", "light_index"),  # the light drawn: index into light_data.lights and its visibility layer
    ("INT", "kernel"),  # filter width in texels: PCF N x N, Poisson disc diameter, PCSS least diameter
    ("INT", "map_size"),  # texels across one layer of the depth array
    ("FLOAT", "bias_constant"),  # constant depth bias, texels along the light axis
    ("FLOAT", "bias_slope"),  # slope-scaled depth bias, texels per tan(angle between normal and light)
    ("FLOAT", "normal_offset"),  # lookup point moved off the surface along the normal, texels
)
"""The visibility pass's settings, one push constant each (24 bytes)."""


def visibility_push_constants(filter_name: str) -> tuple:
    """The settings one filter's shader declares: ``hard`` takes one tap and has no ``kernel``."""
    return tuple(pc for pc in VISIBILITY_PUSH_CONSTANTS if not (filter_name == "hard" and pc[1] == "kernel"))


def visibility_defines(filter_name: str) -> dict:
    """Defines of the visibility shader: its FILTER, and every constant Python shares with it."""
    defines = {"FILTER": FILTER_CODE[filter_name], "PCSS_MAX_RADIUS": float(PCSS_MAX_RADIUS)}
    defines.update({f"FILTER_{name.upper()}": code for name, code in FILTER_CODE.items()})
    defines.update({f"LAYOUT_{name.upper()}": code for name, code in LAYOUT_CODE.items()})
    return defines


def visibility_shader(filter_name: str) -> gpu.types.GPUShader:
    """The visibility shader of one filter (compiled per filter: see the shader's FILTER define)."""
    return gpu_util.fullscreen_shader(
        f"shadow_map_visibility_{filter_name}",
        "shadow_map/visibility_frag.glsl",
        defines=visibility_defines(filter_name),
        typedefs=[gpu_util.LIGHT_BLOCK_GLSL, SLOT_BLOCK_GLSL],
        uniform_bufs=[("LightBlock", "light_data"), ("ShadowBlock", "shadow_data")],
        push_constants=visibility_push_constants(filter_name),
        samplers=[("FLOAT_2D", "g_position"), ("FLOAT_2D", "g_normal"), ("DEPTH_2D_ARRAY", "shadow_depth")],
        outputs=[("FLOAT", "out_vis")],
    )


FILTER_MAX_REACH = 16
"""Texels the PCF and Poisson filters may reach (their largest kernel, 15, reaches 8.5)."""


def margin_texels(filter_name: str) -> int:
    """Padding of every slot window (texels): the filter's reach plus the bilinear footprint.

    PCSS reaches ``PCSS_MAX_RADIUS`` texels (wide penumbrae of large lights need it); the other
    filters share one smaller margin, so switching between them or changing the kernel re-runs
    only the visibility pass."""
    return (PCSS_MAX_RADIUS if filter_name == "pcss" else FILTER_MAX_REACH) + 2


class ShadowMap(Technique):
    """Shadow maps for sun, spot and point lights (see the module docstring)."""

    name = "shadow-map"
    kind = "shadow"
    cli_title = "shadow-map"
    SETTINGS = (
        Setting(
            "size",
            2048,
            "shadow map resolution",
            min=MIN_SIZE,
            max=MAX_SIZE,
            flag="--sm-size",
            unit="texels",
            trades="Larger maps: finer shadow edges, more memory and depth-pass time",
        ),
        Setting(
            "filter",
            "pcf",
            "shadow map filter",
            choices=FILTERS,
            flag="--sm-filter",
            trades="Wider filters: softer, less aliased edges at more texture taps per pixel",
        ),
        Setting(
            "kernel",
            5,
            "filter width in texels: PCF N x N, Poisson disc diameter",
            min=1,
            max=MAX_KERNEL,
            flag="--sm-kernel",
            trades="Bigger kernel: smoother penumbra, cost grows with its square",
        ),
        Setting(
            "bias_constant",
            0.5,
            "constant depth bias",
            min=0.0,
            max=100.0,
            unit="texels",
            flag="--sm-bias-constant",
            trades="More bias: less shadow acne, but shadows detach from contacts (peter-panning)",
        ),
        Setting(
            "bias_slope",
            0.5,
            "slope-scaled depth bias, per unit of the surface's slope (tangent)",
            min=0.0,
            max=100.0,
            unit="texels",
            flag="--sm-bias-slope",
            trades="More slope bias: less acne on grazing surfaces, more peter-panning there",
        ),
        Setting(
            "normal_offset",
            1.0,
            "lookup offset along the normal",
            min=0.0,
            max=100.0,
            unit="texels",
            flag="--sm-normal-offset",
            trades="More offset: less acne, thin shadows shrink",
        ),
        Setting(
            "cull_front",
            False,
            "cull front faces of closed meshes in the depth pass",
            flag="--sm-cull-front",
            trades="Closed meshes: removes acne on lit faces; wrong on open meshes",
        ),
        Setting(
            "reuse_depth",
            True,
            "keep the lights' depth maps while nothing that casts shadows moved",
            trades="Faster redraws, the same image (benchmarks turn it off to time the depth pass)",
        ),
        Setting(
            "light_sizes",
            None,
            "map resolution per light (empty entries take size)",
            kind="int_list",
            min=MIN_SIZE,
            max=MAX_SIZE,
            trades="Smaller maps for minor lights: less depth-pass time",
        ),
    )
    """``size`` is the map resolution of every light; ``light_sizes`` (a list, one entry per light,
    ``None`` entries take ``size``) overrides it per light: the array is as large as the largest,
    a smaller light draws into the centred square of its layer.  ``reuse_depth`` skips the depth
    passes when nothing they depend on changed (benchmarks turn it off to time them)."""

    def __init__(self, renderer):
        super().__init__(renderer)
        self._depth = None  # (size, layers, texture, [framebuffers])
        self._vis = OrderedDict()  # (width, height, layers) -> (texture, [framebuffers]), most recent last
        self._ubo = None
        self._ubo_bytes = None
        self._depth_key = None
        self.counters = {"depth_arrays_built": 0, "visibility_arrays_built": 0, "depth_passes": 0, "depth_reused": 0}

    # -- GPU resources ----------------------------------------------------------------------------
    def _depth_array(self, size: int, layers: int):
        if self._depth is None or self._depth[0] != size or self._depth[1] != layers:
            tex = gpu_util.new_texture((size, size), "shadow maps", layers=layers, format="DEPTH_COMPONENT32F")
            fbs = [gpu.types.GPUFrameBuffer(depth_slot=compat.layer_attachment(tex, i)) for i in range(layers)]
            self._depth = (size, layers, tex, fbs)
            self._depth_key = None
            self.counters["depth_arrays_built"] += 1
        return self._depth[2], self._depth[3]

    def _visibility_array(self, width: int, height: int, layers: int):
        """The visibility array of a frame size; a few sizes are kept (several viewports draw in turn)."""
        key = (width, height, layers)
        item = self._vis.get(key)
        if item is None:
            tex = gpu_util.new_texture((width, height), "shadow-map visibility", layers=layers, format="R16F")
            fbs = [gpu.types.GPUFrameBuffer(color_slots=compat.layer_attachment(tex, i)) for i in range(layers)]
            item = self._vis[key] = (tex, fbs)
            self.counters["visibility_arrays_built"] += 1
            while len(self._vis) > VISIBILITY_ARRAYS_KEPT:
                self._vis.popitem(last=False)
        self._vis.move_to_end(key)
        return item

    def _slot_ubo(self, data: bytes):
        if self._ubo is None:
            self._ubo = gpu.types.GPUUniformBuf(data)
        elif data != self._ubo_bytes:
            self._ubo.update(data)
        self._ubo_bytes = data
        return self._ubo

    def _caster_batch(self, sh, mesh):
        def build():
            from gpu_extras.batch import batch_for_shader

            return batch_for_shader(
                sh, "TRIS", {"pos": mesh.positions.astype(np.float32)}, indices=mesh.triangles.astype(np.int32)
            )

        return self.renderer.resources.cache("shadow_map_caster", mesh.key, build)

    def free(self) -> None:
        self._depth = self._ubo = None
        self._vis.clear()
        self._ubo_bytes = self._depth_key = None

    # -- the frame --------------------------------------------------------------------------------
    def plan(self, scene, settings: dict) -> tuple[list, list, list]:
        """Slots of every light: ``(layouts, slots_per_light, casters_per_light)`` (numpy only)."""
        margin = margin_texels(settings["filter"])
        lo, hi = scene.world_bounds(include_floor=True)
        receivers = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        points = {}
        for obj in scene.objects:
            used = np.unique(obj.mesh.triangles)
            points[id(obj)] = obj.mesh.positions[used] @ obj.matrix[:3, :3].T + obj.matrix[:3, 3]
        layouts, slots, casters = [], [], []
        layer = 0
        for li, light in enumerate(scene.lights):
            size = self.light_size(settings, li)
            objs = [o for o in scene.objects if not o.is_floor or light_below_plane(light, o)]
            if not light.cast_shadow:
                objs = []  # no slot: the composite ignores this light's layer anyway
            pts = np.concatenate([points[id(o)] for o in objs]) if objs else np.zeros((0, 3))
            layout, light_slots_ = light_slots(light, pts, receivers, size, margin, scene.radius)
            for s in light_slots_:
                if s is not None:
                    s.layer = layer
                    layer += 1
            layouts.append(layout)
            slots.append(light_slots_)
            casters.append(objs)
        return layouts, slots, casters

    @staticmethod
    def light_size(settings: dict, index: int) -> int:
        """Map resolution of light ``index``: its ``light_sizes`` entry, else ``size``."""
        sizes = settings.get("light_sizes") or []
        size = sizes[index] if index < len(sizes) and sizes[index] is not None else settings["size"]
        return min(size, settings["size_limit"]) if "size_limit" in settings else size

    def run(self, ctx, settings: dict) -> TechniqueResult:
        scene = ctx.scene
        info = {"warnings": []}
        if not scene.lights:
            info.update(layers=0, map_size=settings["size"])
            return TechniqueResult(visibility=None, info=info)
        gpu_max = int(gpu.capabilities.max_texture_size_get())
        wanted = max(self.light_size(settings, i) for i in range(len(scene.lights)))
        if wanted > gpu_max:
            info["warnings"].append(f"shadow-map size {wanted} exceeds the GPU limit: clamped to {gpu_max}")
            settings = dict(settings, size_limit=gpu_max)
        size = min(wanted, gpu_max)
        if len(settings.get("light_sizes") or []) > len(scene.lights):
            info["warnings"].append("shadow-map: more light_sizes than lights; the extra ones are ignored")
        layouts, slots, casters = self.plan(scene, settings)
        n_layers = sum(s is not None for ls in slots for s in ls)
        max_layers = int(gpu.capabilities.max_texture_layers_get())
        if n_layers > min(MAX_SLOTS, max_layers):
            raise ValueError(
                f"these lights need {n_layers} shadow-map layers, more than the {min(MAX_SLOTS, max_layers)} "
                "supported: use fewer point lights"
            )
        depth_tex, depth_fbs = self._depth_array(size, max(n_layers, 1))
        dsh = depth_shader()
        batches = {id(o): self._caster_batch(dsh, o.mesh) for objs in casters for o in objs}

        # depth passes (skipped when the maps would come out the same)
        key = (
            size,
            settings["cull_front"],
            tuple(
                (s.layer, s.resolution, s.view_proj.tobytes(), s.near, s.far)
                + tuple((o.mesh.key, o.matrix.tobytes()) for o in objs)
                for ls, objs in zip(slots, casters)
                for s in ls
                if s is not None
            ),
        )
        reused = settings["reuse_depth"] and key == self._depth_key
        if reused:
            self.counters["depth_reused"] += 1
        else:
            with ctx.timer.section("sm_depth", depth_fbs[0]):
                self._depth_pass(dsh, slots, casters, batches, depth_fbs, size, settings["cull_front"])
            self._depth_key = key
            self.counters["depth_passes"] += 1

        # slot uniform block: SlotData records, then per light one LightSlots (2 x 4 ints: the
        # +X -X +Y -Y slots | +Z -Z slots, slot_layout, padding)
        data = np.zeros(MAX_SLOTS * SLOT_FLOATS, np.float32)
        faces = np.full((gpu_util.MAX_LIGHTS * 2, 4), -1, np.int32)
        index = 0
        for li, (layout, ls) in enumerate(zip(layouts, slots)):
            faces[2 * li + 1, 2:] = (LAYOUT_CODE[layout], 0)
            for fi, s in enumerate(ls):
                if s is None:
                    continue
                rec = data[index * SLOT_FLOATS : (index + 1) * SLOT_FLOATS]
                rec[:16] = gpu_util.mat_std140(s.lookup_matrix(size))
                rec[16:20] = s.axis
                rec[20:24] = (s.near, 1.0 / (s.far - s.near), 1.0 if s.perspective else 0.0, s.layer)
                rec[24:28] = (s.texel_const, s.texel_per_dist, 0.0, 0.0)
                faces[2 * li + fi // 4, fi % 4] = index
                index += 1
        ubo = self._slot_ubo(data.tobytes() + faces.tobytes())

        # visibility pass, one layer per light
        width, height = ctx.view.width, ctx.view.height
        vis_tex, vis_fbs = self._visibility_array(width, height, len(scene.lights))
        vsh = visibility_shader(settings["filter"])
        with ctx.timer.section("sm_visibility", vis_fbs[-1]):
            vsh.bind()
            vsh.uniform_block("light_data", ctx.light_ubo)
            vsh.uniform_block("shadow_data", ubo)
            vsh.uniform_sampler("g_position", ctx.gbuffer.position)
            vsh.uniform_sampler("g_normal", ctx.gbuffer.normal)
            vsh.uniform_sampler("shadow_depth", depth_tex)
            values = {name: settings[name] for name in ("kernel", "bias_constant", "bias_slope", "normal_offset")}
            values["map_size"] = size
            for li, fb in enumerate(vis_fbs):
                gpu_util.set_push_constants(
                    vsh, visibility_push_constants(settings["filter"]), values | {"light_index": li}
                )
                gpu_util.draw_fullscreen(vsh, fb, (width, height))

        if settings["cull_front"] and any(not o.mesh.report.closed for objs in casters for o in objs if not o.is_floor):
            info["warnings"].append("shadow-map: front-face culling applies to closed meshes only; open ones cull none")
        info.update(
            layers=n_layers,
            map_size=size,
            layouts=layouts,
            depth_bytes=gpu_util.texture_bytes(depth_tex, max(n_layers, 1)),
            visibility_bytes=gpu_util.texture_bytes(vis_tex, len(scene.lights)),
            gpu_bytes=gpu_util.texture_bytes(depth_tex, max(n_layers, 1))
            + gpu_util.texture_bytes(vis_tex, len(scene.lights)),
            depth_reused=bool(reused),
            light_sizes=[self.light_size(settings, i) for i in range(len(scene.lights))],
            texel_world=[[None if s is None else round(s.texel_at_casters, 6) for s in ls] for ls in slots],
        )
        return TechniqueResult(visibility=vis_tex, info=info)

    def _depth_pass(self, dsh, slots, casters, batches, fbs, size, cull_front) -> None:
        dsh.bind()
        for ls, objs in zip(slots, casters):
            for s in ls:
                if s is None:
                    continue
                fb = fbs[s.layer]
                with fb.bind():
                    gpu.state.viewport_set(0, 0, size, size)
                    fb.clear(depth=1.0)
                    gpu.state.viewport_set(*s.viewport(size))
                    gpu.state.depth_test_set("LESS")
                    gpu.state.depth_mask_set(True)
                    gpu.state.blend_set("NONE")
                    gpu.state.color_mask_set(False, False, False, False)
                    vp = s.view_proj
                    axis = s.axis
                    try:
                        for o in objs:
                            m = o.matrix
                            cull = cull_front and not o.is_floor and o.mesh.report.closed
                            flip = np.linalg.det(m[:3, :3]) < 0.0  # a mirroring model matrix turns windings
                            gpu.state.face_culling_set("FRONT" if cull else "NONE")
                            gpu.state.front_facing_set(bool(flip))
                            a = axis[:3] @ m[:3, :3]
                            w = float(axis[:3] @ m[:3, 3] + axis[3])
                            dsh.uniform_float("mvp", mathutils.Matrix((vp @ m).tolist()))
                            dsh.uniform_float("axis", (*a, w))
                            dsh.uniform_float("depth_near", s.near)
                            dsh.uniform_float("depth_inv_range", 1.0 / (s.far - s.near))
                            batches[id(o)].draw(dsh)
                    finally:
                        gpu.state.face_culling_set("NONE")
                        gpu.state.front_facing_set(False)
                        gpu.state.color_mask_set(True, True, True, True)
                        gpu.state.depth_test_set("NONE")
                        gpu.state.depth_mask_set(False)
