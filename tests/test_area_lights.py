"""Lights with a size as Cycles lights them (issue 22): area lights integrated over their emitter.

A floor, a ball right under the light, a box beside it and a ball far off, under one large
light close to them (where a point at the light's centre is furthest from the truth): square,
rectangle and disk area lights, and a point light of radius 0.25.  Each is read from the Blender
scene the way F12 reads it and rendered by the toolkit; Cycles (direct light only, 0 bounces)
renders the very same scene.  With the light's shadow off both sides show shading alone, so every
object's mean colour measures the shading: within 3 % of Cycles', the one under the light included.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_blender_scenes import _erode, _read, _render_engine, _solo_masks

from shadow_addon.reference.scenes import camera as _camera
from shadow_addon.reference.scenes import link as _link
from shadow_addon.reference.scenes import material as _material
from shadow_addon.reference.scenes import mesh_object as _mesh_object

LIGHTS = {
    "square": dict(type="AREA", shape="SQUARE", size=1.4),
    "rectangle": dict(type="AREA", shape="RECTANGLE", size=2.2, size_y=0.6),
    "disk": dict(type="AREA", shape="DISK", size=1.6),
    "ellipse": dict(type="AREA", shape="ELLIPSE", size=2.0, size_y=0.8),
    "point_r025": dict(type="POINT", shadow_soft_size=0.25),
}


def _diffuse(name, base):
    """A Principled material with its specular layer off: a diffuse surface, what the toolkit shades."""
    m = _material(name, base)
    bsdf = next(n for n in m.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    return m


@pytest.fixture
def fresh(gpu_ready):
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield bpy.context.scene
    bpy.ops.wm.read_factory_settings(use_empty=True)


def _area_scene(scene, spec: dict, shadow: bool) -> None:
    """Floor, a ball under the light, a box and a far ball; one sizeable light 1.6 m above the floor."""
    import bpy
    from mathutils import Vector

    from shadow_addon.bridge import scene_build

    _mesh_object(scene, "Floor", bpy.ops.mesh.primitive_plane_add, (0, 0, 0), _diffuse("F", (0.7, 0.7, 0.7)), size=10)
    ball = _mesh_object(
        scene,
        "Under",
        bpy.ops.mesh.primitive_uv_sphere_add,
        (0.0, 0.0, 0.45),
        _diffuse("U", (0.8, 0.3, 0.2)),
        radius=0.45,
        segments=64,
        ring_count=32,
    )
    bpy.ops.object.shade_smooth()
    _mesh_object(
        scene, "Box", bpy.ops.mesh.primitive_cube_add, (1.5, 0.6, 0.4), _diffuse("B", (0.2, 0.45, 0.8)), size=0.8
    )
    _mesh_object(
        scene, "Far", bpy.ops.mesh.primitive_uv_sphere_add, (-2.4, 1.2, 0.5), _diffuse("R", (0.3, 0.8, 0.3)), radius=0.5
    )
    bpy.ops.object.shade_smooth()
    ball.select_set(False)
    spec = dict(spec)
    data = bpy.data.lights.new("Key", spec.pop("type"))
    data.energy = 400.0
    data.use_shadow = shadow
    for k, v in spec.items():
        setattr(data, k, v)
    key = _link(scene, bpy.data.objects.new("Key", data))
    key.location = (0.2, -0.3, 1.6)
    key.rotation_euler = (Vector((0.1, 0.0, 0.0)) - key.location).to_track_quat("-Z", "Y").to_euler()
    key.rotation_euler.z += 0.5  # the shape turned about its axis: its width is not along a world axis
    scene.world = scene_build.world("Black", (0.0, 0.0, 0.0))
    _camera(scene, (0.8, -6.5, 3.6), target=(0.0, 0.2, 0.4), lens=32.0)


def _object_errors(renderer, fresh, tmp_path, name, technique=None):
    scene = _read(fresh)
    view = scene.camera.view(*_size())
    frame = renderer.render(scene, view, technique or "none", passes=True)
    cycles = _render_engine(fresh, "CYCLES", tmp_path, f"cycles_{name}", samples=256)
    masks = _solo_masks(renderer, scene, view)
    hit = np.isfinite(frame.passes["position"][..., 0])
    errors = {}
    for obj in ("Floor", "Under", "Box", "Far"):
        inner = _erode(masks[obj]) & hit
        if obj == "Floor":
            others = masks["Under"] | masks["Box"] | masks["Far"]
            inner &= ~_erode(others)
        ours, theirs = frame.color[inner][:, :3].mean(axis=0), cycles[inner][:, :3].mean(axis=0)
        assert theirs.max() > 0.005, (obj, theirs)
        errors[obj] = float(np.abs(ours - theirs).max() / theirs.max())
    return errors


def _size():
    from shadow_addon.reference.scenes import H, W

    return W, H


@pytest.mark.slow
@pytest.mark.parametrize("name", list(LIGHTS))
def test_shading_of_lights_with_a_size_matches_cycles(fresh, renderer, tmp_path, name):
    """Every object's mean colour within 3 % of Cycles' direct light (shadows off on both sides)."""
    _area_scene(fresh, LIGHTS[name], shadow=False)
    errors = _object_errors(renderer, fresh, tmp_path, name)
    print(name, {k: f"{100 * v:.2f} %" for k, v in errors.items()})  # pytest -s shows them
    assert max(errors.values()) < 0.03, (name, errors)


def test_area_irradiance_tends_to_the_point_formula_far_away(gpu_ready, renderer):
    """A small square light far above the floor: the exact integral is Le * A * cos_e * cos_r / d^2 there."""
    from shadow_addon.core.mesh import TriMesh
    from shadow_addon.core.scene import CameraSpec, Light, Scene, SceneObject
    from shadow_addon.core.view import look_at

    floor = TriMesh(np.array([[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]], float), np.array([[0, 1, 2], [0, 2, 3]]))
    light = Light("area", (0.0, 0.0, 20.0), (0.0, 0.3, -1.0), energy=400.0, shape="SQUARE", size=(0.05, 0.05))
    cam = CameraSpec(look_at((0.0, -0.01, 6.0), (0.0, 0.0, 0.0)), fov_y=np.radians(60.0))
    scene = Scene(objects=[SceneObject(floor, np.eye(4))], lights=[light], camera=cam, ambient=np.zeros(3))
    frame = renderer.render(scene, cam.view(64, 48), "none", passes=True)
    pos = frame.passes["position"]
    hit = np.isfinite(pos[..., 0])
    d = light.position - pos[hit]
    dist = np.linalg.norm(d, axis=1)
    cos_r = d[:, 2] / dist
    cos_e = -(d @ light.direction) / dist
    want = light.energy * cos_r * cos_e / dist**2 * frame.passes["albedo"][hit][:, 0]
    got = frame.color[hit][:, 0]
    assert hit.mean() > 0.5
    assert np.allclose(got, want, rtol=3e-3), np.abs(got / want - 1).max()


def _lit_share(render) -> np.ndarray:
    """Per pixel: the render with the light's shadow over the same render with it off."""
    import bpy

    light = bpy.data.lights["Key"]
    light.use_shadow = True
    shadowed = render("on")
    light.use_shadow = False
    plain = render("off")
    light.use_shadow = True
    return shadowed[..., :3].mean(-1) / np.maximum(plain[..., :3].mean(-1), 1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["square", "rectangle", "disk", "point_r025"])
@pytest.mark.parametrize("technique", ["shadow-map", "shadow-volume"])
def test_shadows_of_lights_with_a_size_are_soft_as_in_cycles(fresh, renderer, tmp_path, name, technique):
    """The floor's lit share (shadows on over shadows off) against Cycles' on average over the shadow
    region, with the settings a Blender scene gets by default (soft from the light's size)."""
    from shadow_addon.render.registry import REGISTRY

    _area_scene(fresh, LIGHTS[name], shadow=True)
    tech = REGISTRY[technique]
    settings = {technique: {s.key: s.blender_default for s in tech.SETTINGS if s.blender_default is not None}}

    def ours(tag):
        scene = _read(fresh)
        return renderer.render(scene, scene.camera.view(*_size()), technique, settings=settings, passes=True).color

    share = _lit_share(ours)
    theirs = _lit_share(lambda tag: _render_engine(fresh, "CYCLES", tmp_path, f"cycles_{name}_{tag}", samples=128))
    scene = _read(fresh)
    view = scene.camera.view(*_size())
    masks = _solo_masks(renderer, scene, view)
    floor = _erode(masks["Floor"]) & ~_erode(masks["Under"] | masks["Box"] | masks["Far"])
    region = floor & (theirs < 0.97)
    assert region.sum() > 500
    err = np.abs(share[region] - theirs[region]).mean()
    bias = (share[region] - theirs[region]).mean()
    print(name, technique, f"lit share error {err:.3f} (mean signed {bias:+.3f}) over {region.sum()} px")
    # issue 22's 0.06 for both: shadow maps draw these lights (large for their distance) from 6 points of
    # their shape, weighed per pixel as the volumes weigh theirs (0.042-0.055 measured; PCSS from the centre
    # alone, before: 0.11-0.14), docs/shadow_map.md
    assert err <= 0.06, (name, technique, err)
