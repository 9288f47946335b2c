"""The scene description every pass reads: plain data, no ``bpy`` types, no GPU.

Units: an OBJ scene is normalised so the mesh's bounding sphere (half its bounding-box
diagonal) has radius 1, it rests on the floor plane z = 0 and is centred on the origin
in x and y.  Placement of lights and cameras is given around the centre of the mesh's
bounding box: elevation above the floor plane, azimuth from +X towards +Y, distance in
bounding-sphere radii.

Lighting model (shared by every technique, documented in docs/ARCHITECTURE.md):
``radiance = albedo * ao * (ambient + sum_i color_i * energy_i * max(N.L_i, 0) * falloff_i * visibility_i)``
where ``falloff`` is 1 for a sun, ``spot_cone / d^2`` for point and spot lights and
``max(cos_emit, 0) / d^2`` for an area light (a one-sided emitter facing ``direction``).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .mesh import TriMesh, floor_mesh
from .view import View, look_at, perspective

LIGHT_TYPES = ("sun", "spot", "point", "area")
BLENDS = ("opaque", "clip", "blend")
"""How a material's opacity shows.  ``clip``: an alpha image cuts it (and its shadow-map shadow) where
the opacity is below ALPHA_THRESHOLD; ``blend``: drawn over what is behind it with its opacity (the
transparency pass, sorted back to front by object).  See docs/addon.md, "Transparency"."""
ALPHA_THRESHOLD = 0.5
"""Opacity below which a clipped surface is cut away, and below which a see-through surface casts no
shadow (its shadow is the nearer of "none" and "opaque" to the light it lets through)."""
AREA_SHAPES = ("SQUARE", "RECTANGLE", "DISK", "ELLIPSE")
FLOOR_SIZE_RADII = 10.0
"""Side of the checker floor, in bounding-sphere radii."""
CHECKER_SIZE_RADII = 0.5
"""Side of one checker square, in bounding-sphere radii."""
DEFAULT_IRRADIANCE = 0.7
"""A default light gives this irradiance at the mesh centre (so N default lights never blow out)."""

CHECKER_COLORS = ((0.8, 0.8, 0.8), (0.18, 0.18, 0.2))
"""The checker floor's light and dark albedo (linear)."""

RIG_COLORS = (
    (1.0, 0.45, 0.35),
    (0.4, 1.0, 0.45),
    (0.4, 0.55, 1.0),
    (1.0, 0.9, 0.4),
    (0.9, 0.45, 1.0),
    (0.4, 0.95, 1.0),
    (1.0, 0.7, 0.5),
    (0.7, 0.7, 0.7),
)


@dataclass(frozen=True)
class PlacementKey:
    """One key of a ``--light`` / ``--camera`` spec: its default and what it means, declared once.

    The command line's parser and ``--help``, :func:`light_from_placement` / :func:`camera_from_placement`
    and the README's rows read these (a test keeps the README in step).
    """

    key: str
    default: object
    help: str
    arg: str = ""
    """The keyword of the placement function when it differs from ``key`` (``radius`` -> ``light_radius``)."""
    default_text: str = ""
    """How ``--help`` shows a default that is not a number (``energy``: worked out from the distance)."""

    @property
    def shown_default(self) -> str:
        if self.default_text:
            return self.default_text
        if isinstance(self.default, tuple):
            return ",".join(f"{v:g}" for v in self.default)
        return f"{self.default:g}"

    def describe(self) -> str:
        """``"elev (default 45): degrees above the floor, ..."``."""
        return f"{self.key} (default {self.shown_default}): {self.help}"


LIGHT_PLACEMENT = (
    PlacementKey("elev", 45.0, "degrees above the floor, around the mesh's bounding-box centre"),
    PlacementKey("azim", 30.0, "degrees from +X towards +Y"),
    PlacementKey("dist", 4.0, "bounding radii from the centre"),
    PlacementKey("color", (1.0, 1.0, 1.0), "R,G,B"),
    PlacementKey("energy", None, "strength", default_text="irradiance 0.7 at the mesh's centre"),
    PlacementKey("angle", 60.0, "spot cone, degrees"),
    PlacementKey("blend", 0.15, "spot edge softness 0..1"),
    PlacementKey(
        "radius",
        0.0,
        "light size for soft shadows: bounding radii; for a sun the tangent of its angular radius",
        arg="light_radius",
    ),
    PlacementKey("size", 0.0, "an area light's side, bounding radii: a square emitter facing the mesh"),
)
"""The keys of a light spec (``--light spot:elev=60:angle=40``), in the order ``--help`` lists them."""

CAMERA_PLACEMENT = (
    PlacementKey("elev", 25.0, "degrees above the floor, around the mesh's bounding-box centre"),
    PlacementKey("azim", -60.0, "degrees from +X towards +Y"),
    PlacementKey("dist", None, "bounding radii from the centre", default_text="the bounding sphere fits the view"),
    PlacementKey("fov", 40.0, "vertical field of view, degrees, 1..170"),
    PlacementKey("pos", None, "X,Y,Z in world units, instead of elev/azim/dist", default_text="unset"),
    PlacementKey("target", None, "X,Y,Z in world units, with pos", default_text="the mesh's centre"),
)
"""The keys of a camera spec (``--camera elev=30:fov=50``)."""

LIGHT_DEFAULTS = {p.key: p.default for p in LIGHT_PLACEMENT}
CAMERA_DEFAULTS = {p.key: p.default for p in CAMERA_PLACEMENT}


def spherical(elev_deg: float, azim_deg: float) -> np.ndarray:
    """Unit vector at ``elev`` above the XY plane and ``azim`` from +X towards +Y."""
    e, a = np.radians(elev_deg), np.radians(azim_deg)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


@dataclass
class Light:
    """A light.  ``direction`` is the unit vector it shines along (from the light into the scene)."""

    type: str
    position: np.ndarray
    direction: np.ndarray
    color: np.ndarray = field(default_factory=lambda: np.ones(3))
    energy: float = 1.0
    spot_angle: float = np.radians(LIGHT_DEFAULTS["angle"])  # full cone angle, radians
    spot_blend: float = LIGHT_DEFAULTS["blend"]  # share of the cone's half angle that fades out
    radius: float = 0.0  # light size, for soft shadows
    cast_shadow: bool = True  # False: it lights, but nothing shadows it
    shape: str = "SQUARE"  # area lights: SQUARE, RECTANGLE, DISK or ELLIPSE
    size: tuple = (0.0, 0.0)  # area lights: extent along the light's local x and y, world units
    tangent: np.ndarray | None = None  # area lights: the light's local x axis (its shape's width direction)
    soft_falloff: bool = False  # point/spot: Blender's Soft Falloff (irradiance / (d^2 + radius^2), as Cycles)

    def __post_init__(self):
        if self.type not in LIGHT_TYPES:
            raise ValueError(f"unknown light type {self.type!r} (expected one of {', '.join(LIGHT_TYPES)})")
        self.position = np.asarray(self.position, dtype=np.float64).reshape(3)
        d = np.asarray(self.direction, dtype=np.float64).reshape(3)
        n = np.linalg.norm(d)
        if not np.isfinite(n) or n < 1e-12:
            raise ValueError("light direction is zero (light and target coincide)")
        self.direction = d / n
        self.color = np.asarray(self.color, dtype=np.float64).reshape(3)
        if not (np.all(np.isfinite(self.position)) and np.all(np.isfinite(self.color))):
            raise ValueError("light position or colour is not finite")
        if not np.isfinite(self.energy) or self.energy < 0:
            raise ValueError(f"light energy must be a finite number >= 0, got {self.energy}")
        if self.type == "spot" and not (0.0 < self.spot_angle < np.pi):
            raise ValueError(f"spot angle must be between 0 and 180 degrees, got {np.degrees(self.spot_angle):g}")
        self.spot_blend = float(np.clip(self.spot_blend, 0.0, 1.0))
        self.radius = max(float(self.radius), 0.0)
        self.cast_shadow = bool(self.cast_shadow)
        if self.type == "area" and self.shape not in AREA_SHAPES:
            raise ValueError(f"area light shape must be one of {', '.join(AREA_SHAPES)}, got {self.shape!r}")
        self.size = tuple(max(float(v), 0.0) for v in self.size)
        if self.tangent is not None:
            self.tangent = np.asarray(self.tangent, dtype=np.float64).reshape(3)

    @property
    def cos_outer(self) -> float:
        return float(np.cos(self.spot_angle / 2.0)) if self.type == "spot" else -2.0

    @property
    def cos_inner(self) -> float:
        if self.type != "spot":
            return -1.0
        inner = float(np.cos(self.spot_angle / 2.0 * (1.0 - self.spot_blend)))
        return max(inner, self.cos_outer + 1e-5)  # smoothstep needs edge0 < edge1

    def to_dict(self) -> dict:
        return {
            "type": self.type,
            "position": self.position.tolist(),
            "direction": self.direction.tolist(),
            "color": self.color.tolist(),
            "energy": float(self.energy),
            "spot_angle": float(np.degrees(self.spot_angle)) if self.type == "spot" else None,
            "spot_blend": float(self.spot_blend) if self.type == "spot" else None,
            "radius": float(self.radius),
            "cast_shadow": self.cast_shadow,
            "shape": self.shape if self.type == "area" else None,
            "size": list(self.size) if self.type == "area" else None,
            "tangent": self.tangent.tolist() if self.tangent is not None else None,
            "soft_falloff": self.soft_falloff,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Light:
        return cls(
            type=d["type"],
            position=d["position"],
            direction=d["direction"],
            color=d.get("color", (1, 1, 1)),
            energy=d.get("energy", 1.0),
            spot_angle=np.radians(d["spot_angle"] if d.get("spot_angle") is not None else LIGHT_DEFAULTS["angle"]),
            spot_blend=d.get("spot_blend") if d.get("spot_blend") is not None else LIGHT_DEFAULTS["blend"],
            radius=d.get("radius", 0.0),
            cast_shadow=d.get("cast_shadow", True),
            shape=d.get("shape") or "SQUARE",
            size=tuple(d.get("size") or (0.0, 0.0)),
            tangent=d.get("tangent"),
            soft_falloff=d.get("soft_falloff", False),
        )


@dataclass(eq=False)
class Image:
    """A texture's pixels, linear RGB (row 0 at the *bottom*, as Blender and OpenGL store them)."""

    name: str
    pixels: np.ndarray  # (H, W, 4) float32 linear
    interpolation: str = "Linear"  # "Linear" (bilinear) or "Closest"

    def __post_init__(self):
        self.pixels = np.ascontiguousarray(self.pixels, dtype=np.float32)

    @cached_property
    def key(self) -> str:
        h = hashlib.blake2b(digest_size=16)
        h.update(self.pixels.tobytes())
        h.update(str(self.pixels.shape).encode())
        return h.hexdigest()


@dataclass(eq=False)
class Material:
    """What the G-buffer reads for a material: a linear albedo colour, or an image sampled with the UVs, or
    the mesh's colour attribute (``vertex_colors``); and the linear radiance it emits (``emission``,
    added unlit as Cycles shows an emitter to the camera)."""

    name: str
    color: np.ndarray = field(default_factory=lambda: np.array([0.8, 0.8, 0.8]))
    image: Image | None = None
    emission: np.ndarray = field(default_factory=lambda: np.zeros(3))
    vertex_colors: bool = False
    alpha: float = 1.0  # constant opacity (Principled Alpha)
    alpha_image: Image | None = None  # an image whose alpha channel is the opacity (at the UVs)
    blend: str = "opaque"  # BLENDS: how the opacity shows (see the module's transparency rules)

    def __post_init__(self):
        self.color = np.asarray(self.color, dtype=np.float64).reshape(3)
        self.emission = np.asarray(self.emission, dtype=np.float64).reshape(3)
        if self.blend not in BLENDS:
            raise ValueError(f"material {self.name!r}: blend must be one of {', '.join(BLENDS)}, got {self.blend!r}")

    @property
    def emits(self) -> bool:
        return bool(np.any(self.emission > 0.0))

    @property
    def shadow_cutout(self) -> bool:
        """Whether its shadow has holes: the depth pass discards where the opacity is below
        :data:`ALPHA_THRESHOLD` (a clipped material, or a blended one with an alpha image)."""
        return self.blend != "opaque" and self.alpha_image is not None

    @property
    def casts_shadow(self) -> bool:
        """False for a see-through material whose constant opacity is below :data:`ALPHA_THRESHOLD`."""
        return self.blend == "opaque" or self.alpha_image is not None or self.alpha >= ALPHA_THRESHOLD

    def to_dict(self) -> dict:
        out = {"name": self.name, "color": self.color.tolist(), "image": self.image.name if self.image else None}
        if self.emits:
            out["emission"] = self.emission.tolist()
        if self.vertex_colors:
            out["vertex_colors"] = True
        if self.blend != "opaque":
            out.update(blend=self.blend, alpha=float(self.alpha), alpha_image=getattr(self.alpha_image, "name", None))
        return out


@dataclass(eq=False)
class SceneObject:
    """A mesh placed in the world.  ``checker`` > 0 gives the checker-floor material.

    ``materials`` (indexed by the mesh's ``material_index``) give the albedo per triangle;
    triangles whose index has no material, and objects without materials, use ``color``.

    ``instances``: ``None`` for one placement (``matrix``), or an ``(N, 4, 4)`` array of object -> world
    matrices, one per instance: the object is then drawn, casts and is culled once per row, and ``matrix`` is
    only ``instances[0]`` (kept so code that needs one frame, e.g. the floor's plane, still has one; it
    places nothing by itself).  Code that handles one placement only reads :meth:`placements` or calls
    :meth:`instance` / :func:`~shadow_addon.render.instancing.expand_instances`; none may draw ``matrix``
    alone.  :func:`~shadow_addon.render.instancing.group_instances` makes them inside the renderer.
    """

    mesh: TriMesh
    matrix: np.ndarray  # raw mesh coordinates -> world
    color: np.ndarray = field(default_factory=lambda: np.array([0.8, 0.8, 0.8]))
    checker: float = 0.0  # checker square size in local units; 0 = plain colour
    checker_colors: tuple = CHECKER_COLORS
    materials: list = field(default_factory=list)
    name: str = ""
    holdout: bool = False  # Blender's holdout: occludes and casts shadows, shows as alpha 0
    instances: np.ndarray | None = None  # (N, 4, 4) object -> world per instance (see the class docstring)

    def __post_init__(self):
        if self.instances is not None:
            self.instances = np.ascontiguousarray(self.instances, dtype=np.float64).reshape(-1, 4, 4)
            if len(self.instances) == 0:
                raise ValueError(f"object {self.name or self.mesh.name!r}: instances is empty")
            self.matrix = self.instances[0]
        self.matrix = np.asarray(self.matrix, dtype=np.float64).reshape(4, 4)
        self.color = np.asarray(self.color, dtype=np.float64).reshape(3)
        self.name = self.name or self.mesh.name

    def material(self, index: int) -> Material | None:
        return self.materials[index] if 0 <= index < len(self.materials) else None

    @property
    def blended(self) -> bool:
        """Whether any of its materials is blended (drawn by the transparency pass, not the G-buffer)."""
        return any(m is not None and m.blend == "blend" for m in self.materials)

    @property
    def shadow_cutout(self) -> bool:
        """Whether its shadow-map depth needs the opacity of its materials (see :attr:`Material.shadow_cutout`)."""
        return any(m is not None and (m.shadow_cutout or not m.casts_shadow) for m in self.materials)

    @property
    def casts_shadow(self) -> bool:
        """False when every triangle is of a see-through material too thin to cast (Material.casts_shadow)."""
        groups = [index for index, _tris in self.mesh.material_groups]
        return any(self.material(i) is None or self.material(i).casts_shadow for i in groups)

    @property
    def is_floor(self) -> bool:
        return self.mesh.source.get("type") == "floor"

    @property
    def count(self) -> int:
        """How many placements it has: ``len(instances)``, else 1."""
        return 1 if self.instances is None else len(self.instances)

    def placements(self) -> np.ndarray:
        """Every object -> world matrix it is drawn with, ``(count, 4, 4)``."""
        return self.matrix[None] if self.instances is None else self.instances

    def instance(self, i: int) -> SceneObject:
        """Placement ``i`` as an object of its own (the same mesh, materials and flags; no ``instances``)."""
        import dataclasses

        if self.instances is None:
            return self
        return dataclasses.replace(self, matrix=self.instances[i].copy(), instances=None)

    def world_positions(self) -> np.ndarray:
        """The mesh's vertices in the world, every instance's after the other (``count * V`` rows)."""
        p = self.mesh.positions
        if self.instances is None:
            return p @ self.matrix[:3, :3].T + self.matrix[:3, 3]
        m = self.instances
        return (np.einsum("nij,vj->nvi", m[:, :3, :3], p) + m[:, None, :3, 3]).reshape(-1, 3)

    def world_box(self, exact: bool = True) -> tuple[np.ndarray, np.ndarray] | None:
        """``(lo, hi)`` of :meth:`world_positions` (kept per placements; ``exact`` False: of the mesh's box under
        each placement, never smaller): :func:`.instances.world_box`."""
        from .instances import world_box

        return world_box(self, exact)

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "source": dict(self.mesh.source),
            "materials": [m.to_dict() if m is not None else None for m in self.materials],
            "matrix": self.matrix.tolist(),
            **({"instances": len(self.instances)} if self.instances is not None else {}),
            "color": self.color.tolist(),
            "checker": float(self.checker),
            "report": self.mesh.report.as_dict() if not self.is_floor else None,
            **({"holdout": True} if self.holdout else {}),
        }


@dataclass
class CameraSpec:
    """A camera: a world-to-view matrix and a vertical field of view; makes a :class:`View`."""

    view_matrix: np.ndarray
    fov_y: float = np.radians(40.0)
    near: float = 0.05
    far: float = 100.0
    proj_matrix: np.ndarray | None = None  # explicit projection (from a sidecar); overrides fov

    def view(self, width: int, height: int) -> View:
        proj = self.proj_matrix
        if proj is None:
            proj = perspective(self.fov_y, width / height, self.near, self.far)
        return View(width, height, self.view_matrix, proj)

    @property
    def position(self) -> np.ndarray:
        return np.linalg.inv(self.view_matrix)[:3, 3]


@dataclass(eq=False)
class Scene:
    objects: list[SceneObject]
    lights: list[Light]
    camera: CameraSpec
    ambient: np.ndarray = field(default_factory=lambda: np.array([0.06, 0.06, 0.07]))
    background: np.ndarray = field(default_factory=lambda: np.array([0.03, 0.035, 0.045]))
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))  # placement frame centre
    radius: float = 1.0  # placement frame unit (bounding-sphere radius)
    warnings: list = field(default_factory=list)  # what the scene's source could not read (one line each)

    def world_bounds(self, include_floor: bool = True, exact: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The world bounds of every object's vertices (``include_floor`` False: the floor's left out; ``exact``
        False: of their mesh boxes, see :meth:`SceneObject.world_box`)."""
        from .instances import next_round

        next_round()
        boxes = [o.world_box(exact) for o in self.objects if include_floor or not o.is_floor]
        boxes = [b for b in boxes if b is not None]
        if not boxes:
            return self.center - self.radius, self.center + self.radius
        return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)

    def to_dict(self) -> dict:
        return {
            "objects": [o.to_dict() for o in self.objects],
            "lights": [light.to_dict() for light in self.lights],
            "ambient": self.ambient.tolist(),
            "background": self.background.tolist(),
            "frame": {"center": self.center.tolist(), "radius": float(self.radius)},
        }


# -- building scenes --------------------------------------------------------------------------


def normalising_matrix(mesh: TriMesh, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """World matrix that scales the mesh to bounding-sphere radius 1 and stands it on z = 0.

    Returns ``(matrix, center, radius)`` with center/radius of the placed mesh's bounding box.
    """
    p = mesh.positions[np.unique(mesh.triangles)] @ axes[:3, :3].T
    lo, hi = p.min(axis=0), p.max(axis=0)
    half_diag = float(np.linalg.norm(hi - lo)) / 2.0
    scale = 1.0 / half_diag if half_diag > 0 else 1.0
    centre = (lo + hi) / 2.0
    translate = np.array([-centre[0], -centre[1], -lo[2]]) * scale
    m = np.eye(4)
    m[:3, :3] = scale * axes[:3, :3]
    m[:3, 3] = translate
    placed_center = np.array([0.0, 0.0, (hi[2] - lo[2]) / 2.0 * scale])
    return m, placed_center, 1.0


def light_from_placement(
    type: str,
    center: np.ndarray,
    radius: float,
    elev: float = LIGHT_DEFAULTS["elev"],
    azim: float = LIGHT_DEFAULTS["azim"],
    dist: float = LIGHT_DEFAULTS["dist"],
    color=LIGHT_DEFAULTS["color"],
    energy: float | None = LIGHT_DEFAULTS["energy"],
    angle: float = LIGHT_DEFAULTS["angle"],
    blend: float = LIGHT_DEFAULTS["blend"],
    light_radius: float = LIGHT_DEFAULTS["radius"],
    size: float = LIGHT_DEFAULTS["size"],
) -> Light:
    """A light placed in the scene's frame (degrees, bounding-sphere radii), aimed at the centre
    (:data:`LIGHT_PLACEMENT` says what each key means)."""
    for name, value in (("elev", elev), ("azim", azim), ("dist", dist)):
        if not np.isfinite(value):
            raise ValueError(f"light {name} must be finite, got {value}")
    if type in ("point", "spot", "area") and dist <= 0:
        raise ValueError(f"light dist must be > 0 bounding radii, got {dist:g}")
    d = spherical(elev, azim)
    position = center + d * dist * radius
    # a sun's size is an angle (its radius reads as tan of the angular radius), the others' a length in
    # bounding radii; an area light without a radius of its own softens by half its side
    if type == "sun":
        light_size = light_radius
    elif type == "area" and not light_radius:
        light_size = 0.5 * size * radius
    else:
        light_size = light_radius * radius
    if energy is None:
        energy = DEFAULT_IRRADIANCE * (1.0 if type == "sun" else (dist * radius) ** 2)
    return Light(
        type=type,
        position=position,
        direction=-d,
        color=color,
        energy=energy,
        spot_angle=np.radians(angle),
        spot_blend=blend,
        radius=light_size,
        size=(size * radius, size * radius),
    )


def default_rig(n: int, center: np.ndarray, radius: float, type: str = "spot") -> list[Light]:
    """The original project's several coloured lights: ``n`` lights spread in azimuth."""
    lights = []
    for i in range(n):
        lights.append(
            light_from_placement(
                type,
                center,
                radius,
                elev=50.0 - 10.0 * (i % 2),
                azim=30.0 + 360.0 * i / max(n, 1),
                color=RIG_COLORS[i % len(RIG_COLORS)],
            )
        )
    return lights


def camera_from_placement(
    center: np.ndarray,
    radius: float,
    elev: float = CAMERA_DEFAULTS["elev"],
    azim: float = CAMERA_DEFAULTS["azim"],
    dist: float | None = CAMERA_DEFAULTS["dist"],
    fov: float = CAMERA_DEFAULTS["fov"],
    pos=CAMERA_DEFAULTS["pos"],
    target=CAMERA_DEFAULTS["target"],
) -> CameraSpec:
    """A camera in the scene's frame; with ``pos`` (and ``target``), in world units instead."""
    if not (1.0 <= fov <= 170.0):
        raise ValueError(f"camera fov must be between 1 and 170 degrees, got {fov:g}")
    fov_y = np.radians(fov)
    if pos is not None:
        eye = np.asarray(pos, dtype=np.float64)
        tgt = np.asarray(target if target is not None else center, dtype=np.float64)
    else:
        if dist is None:
            # fit the bounding sphere with margin, and see some floor around it
            dist = 1.6 / np.sin(fov_y / 2.0)
        eye = center + spherical(elev, azim) * dist * radius
        tgt = center
    view = look_at(eye, tgt)
    reach = float(np.linalg.norm(eye - tgt)) + FLOOR_SIZE_RADII * radius
    return CameraSpec(view_matrix=view, fov_y=fov_y, near=0.02 * radius, far=reach * 1.5)


def scene_from_mesh(
    mesh: TriMesh,
    axes: np.ndarray,
    n_lights: int = 3,
    lights: list[Light] | None = None,
    camera: CameraSpec | None = None,
    color=(0.8, 0.8, 0.8),
) -> Scene:
    """The original project's scene: the mesh on a checker floor, coloured lights, a framing camera."""
    matrix, center, radius = normalising_matrix(mesh, axes)
    floor = floor_mesh(FLOOR_SIZE_RADII * radius)
    objects = [
        SceneObject(mesh, matrix, color=color),
        SceneObject(floor, np.eye(4), checker=CHECKER_SIZE_RADII * radius),
    ]
    if lights is None:
        lights = default_rig(n_lights, center, radius)
    if camera is None:
        camera = camera_from_placement(center, radius)
    return Scene(objects=objects, lights=lights, camera=camera, center=center, radius=radius)


def default_mesh_path() -> str:
    """The dodecahedron shipped with the project (the original's example mesh)."""
    import os

    return os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(__file__))), "assets", "dodecahedron.obj")


def light_mask(light: Light, position: np.ndarray, normal: np.ndarray, min_ndotl: float = 0.1) -> np.ndarray:
    """Pixels a light can light at all: surface, N.L > ``min_ndotl`` and inside a spot's cone.

    ``position``/``normal`` are (..., 3) with NaN where nothing was hit.  This is the set
    of pixels over which every shadow metric is taken.
    """
    valid = np.all(np.isfinite(position), axis=-1)
    pos = np.where(valid[..., None], position, 0.0)
    if light.type == "sun":
        to_light = np.broadcast_to(-light.direction, pos.shape)
    else:
        to_light = light.position - pos
        to_light = to_light / np.maximum(np.linalg.norm(to_light, axis=-1, keepdims=True), 1e-12)
    ndotl = np.einsum("...c,...c->...", np.nan_to_num(normal), to_light)
    mask = valid & (ndotl > min_ndotl)
    if light.type == "spot":
        mask &= np.einsum("...c,c->...", -to_light, light.direction) > light.cos_outer
    if light.type == "area":  # one-sided: only what lies in front of the emitter
        mask &= np.einsum("...c,c->...", -to_light, light.direction) > 0.0
    return mask
