"""Blender scenes as users build them: instances, materials, Blender's normals, area lights, visibility.

Each test builds its scene with ``bpy`` in a fresh file, reads it with the same
``bridge.sync.scene_from_blender`` the add-on's engine uses (``render=True``: what F12 reads)
and renders it with the toolkit's renderer; Workbench and Cycles render the very same
Blender scene as independent references.
"""

from __future__ import annotations

import numpy as np
import pytest

from shadow_addon.reference.scenes import H, W
from shadow_addon.reference.scenes import camera as _camera
from shadow_addon.reference.scenes import link as _link
from shadow_addon.reference.scenes import material as _material
from shadow_addon.reference.scenes import mesh_object as _mesh_object
from shadow_addon.reference.scenes import user_scene as _user_scene


@pytest.fixture
def fresh(gpu_ready):
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield bpy.context.scene
    bpy.ops.wm.read_factory_settings(use_empty=True)


def _read(scene, **kw):
    import bpy

    from shadow_addon.bridge.sync import scene_from_blender

    return scene_from_blender(scene, bpy.context.evaluated_depsgraph_get(), W, H, render=True, **kw)


def _render_engine(scene, engine, tmp_path, name, samples=16):
    """Render the Blender scene itself with one of Blender's engines; linear RGBA, row 0 at the top."""
    import bpy

    from shadow_addon.output import files

    scene.render.engine = engine
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.dither_intensity = 0.0
    if engine == "CYCLES":
        scene.cycles.samples = samples
        scene.cycles.device = "CPU"
        scene.cycles.max_bounces = 0
        scene.cycles.use_denoising = False
        scene.render.filter_size = 0.01  # no pixel filter: pixel centres, as the rasteriser samples
    path = str(tmp_path / f"{name}.exr")
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return files.read_image(path)


def _solo_masks(renderer, scene, view):
    """Pixels of each object drawn alone (objects do not overlap on screen in these scenes)."""
    from shadow_addon.core.scene import Scene

    masks = {}
    for o in scene.objects:
        solo = Scene(objects=[o], lights=[], camera=scene.camera)
        pos = renderer.render(solo, view, passes=True, read_color=False).passes["position"]
        hit = np.isfinite(pos[..., 0])
        masks[o.name] = masks.get(o.name, np.zeros_like(hit)) | hit
    return masks


def _erode(mask: np.ndarray) -> np.ndarray:
    """Pixels whose 4 neighbours are in the mask too (away from silhouettes)."""
    m = mask.copy()
    m[1:] &= mask[:-1]
    m[:-1] &= mask[1:]
    m[:, 1:] &= mask[:, :-1]
    m[:, :-1] &= mask[:, 1:]
    return m


def test_every_instance_is_drawn_with_its_material(fresh, renderer, tmp_path):
    """Coverage equals Workbench's (independent of our reader); each object's albedo is its material's."""
    expected = _user_scene(fresh)
    scene = _read(fresh)
    names = sorted({o.name for o in scene.objects})
    assert names == sorted(expected), names  # nothing hidden, nothing missing
    import bpy

    points = len(bpy.data.objects["Grid"].data.vertices)
    assert points >= 4 and sum(o.name == "Grid" for o in scene.objects) == points  # one per point
    assert sum(o.name == "Cylinder" for o in scene.objects) == 1  # the array is one evaluated mesh
    suz = [o for o in scene.objects if o.name in ("Suzanne", "Twin")]
    assert suz[0].mesh.key == suz[1].mesh.key  # a linked duplicate: the same content, one GPU upload
    assert any("'Odd'" in w for w in scene.warnings) and len(scene.warnings) == 1

    view = scene.camera.view(W, H)
    frame = renderer.render(scene, view, passes=True)
    ours = np.isfinite(frame.passes["position"][..., 0])
    fresh.display.shading.light = "FLAT"
    fresh.display.shading.color_type = "MATERIAL"
    fresh.display.render_aa = "OFF"
    fresh.render.film_transparent = True
    wb = _render_engine(fresh, "BLENDER_WORKBENCH", tmp_path, "wb")
    theirs = wb[..., 3] > 0.5
    assert theirs.mean() > 0.05
    assert np.mean(ours != theirs) < 0.005, np.mean(ours != theirs)

    albedo = frame.passes["albedo"]
    masks = _solo_masks(renderer, scene, view)
    for name, colour in expected.items():
        inner = _erode(masks[name]) & ours
        assert inner.sum() > 30, name
        if colour is not None:
            mean = albedo[inner].mean(axis=0)
            assert np.abs(mean - colour).max() < 2 / 255, (name, mean, colour)
    # the image: left half red, right half blue (sRGB 0.8 / 0.1 decoded), sampled closest
    inner = _erode(masks["Plane"]) & ours
    cols = np.nonzero(inner.any(axis=0))[0]
    mid = (cols.min() + cols.max()) / 2
    left, right = inner.copy(), inner.copy()
    left[:, int(mid) - 2 :] = False
    right[:, : int(mid) + 3] = False
    red = np.where(np.array([0.8, 0.1, 0.1]) <= 0.04045, 0, ((np.array([0.8, 0.1, 0.1]) + 0.055) / 1.055) ** 2.4)
    np.testing.assert_allclose(albedo[left].mean(axis=0), red, atol=2 / 255)
    np.testing.assert_allclose(albedo[right].mean(axis=0), red[::-1], atol=2 / 255)


def test_instances_are_read_once_and_counted_against_the_limit(fresh, renderer):
    import bpy

    from shadow_addon.bridge.sync import SceneSync, SceneTooLarge

    _user_scene(fresh)
    import bmesh

    grid = bpy.data.objects["Grid"]
    bm = bmesh.new()
    bmesh.ops.create_grid(bm, x_segments=12, y_segments=12, size=1.0)  # 144+ points: as many instances
    bm.to_mesh(grid.data)
    bm.free()
    cache = SceneSync()
    scene = _read(fresh, cache=cache)
    cubes = [o for o in scene.objects if o.name == "Grid"]
    assert len(cubes) > 50 and len({id(o.mesh) for o in cubes}) == 1
    reads = cache.stats["mesh_reads"]
    assert reads == len({o.name for o in scene.objects})  # one read per source object, not per instance
    again = _read(fresh, cache=cache)
    assert cache.stats["mesh_reads"] == reads and len(again.objects) == len(scene.objects)
    renderer.resources.begin_frame()
    renderer.render(scene, scene.camera.view(64, 48), read_color=False)
    built = renderer.resources.stats["gbuffer_batch_built"]
    renderer.render(again, again.camera.view(64, 48), read_color=False)
    assert renderer.resources.stats["gbuffer_batch_built"] == built
    # the triangle limit is about memory: each distinct mesh once, however many instances draw it
    unique = sum(len(m.triangles) for m in {id(o.mesh): o.mesh for o in scene.objects}.values())
    assert sum(len(o.mesh.triangles) for o in scene.objects) > unique
    assert len(_read(fresh, max_triangles=unique).objects) == len(scene.objects)
    with pytest.raises(SceneTooLarge, match="mesh instances"):
        _read(fresh, max_triangles=unique - 1)


@pytest.mark.slow
def test_a_two_million_triangle_mesh_renders_with_default_settings(fresh, renderer, monkeypatch):
    """The triangle limit comes from memory (0, the property's default: automatic): 2.1M triangles render;
    a budget that cannot hold them refuses in one line with the estimate."""
    import bpy

    from shadow_addon.bridge.sync import SceneTooLarge

    monkeypatch.delenv("SHADOW_TOOLKIT_GPU_MEMORY_MB", raising=False)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=1025, y_subdivisions=1025, size=4)
    bpy.ops.object.light_add(type="SUN", location=(0, 0, 5))
    _camera(fresh, (0.0, -5.0, 4.0), target=(0.0, 0.0, 0.0))
    scene = _read(fresh, max_triangles=0)
    assert sum(len(o.mesh.triangles) for o in scene.objects) > 2_000_000
    frame = renderer.render(scene, scene.camera.view(64, 48), "shadow-map", passes=True)
    assert np.isfinite(frame.passes["position"][..., 0]).mean() > 0.3
    monkeypatch.setenv("SHADOW_TOOLKIT_GPU_MEMORY_MB", "256")
    with pytest.raises(SceneTooLarge, match="GiB of GPU memory"):
        _read(fresh, max_triangles=0)


def test_hidden_and_excluded_objects_are_not_drawn_and_holdouts_are_marked(fresh):
    import bpy

    _user_scene(fresh)
    bpy.data.objects["Twin"].is_holdout = True
    objects = {o.name: o for o in _read(fresh).objects}
    assert "Hidden" not in objects and "Ico" in objects
    assert objects["Twin"].holdout and not objects["Ico"].holdout  # drawn (it occludes), shown as alpha 0
    viewport = {o.name for o in _read_viewport(fresh)}
    assert "Hidden" in viewport  # hide_render hides it from renders only
    bpy.data.objects["Suzanne"].hide_set(True)
    assert "Suzanne" not in {o.name for o in _read_viewport(fresh, visible=lambda o: o.visible_get())}


def _read_viewport(scene, **kw):
    import bpy

    from shadow_addon.bridge.sync import scene_from_blender

    return scene_from_blender(scene, bpy.context.evaluated_depsgraph_get(), W, H, **kw).objects


@pytest.mark.parametrize("shading", ["flat", "smooth", "auto"])
def test_blender_normals_reach_the_gbuffer(fresh, renderer, shading):
    """A cube shaded flat, smooth or smooth-by-angle: the G-buffer holds Blender's corner normals."""
    import bpy

    bpy.ops.mesh.primitive_cube_add(location=(0, 0, 0))
    cube = bpy.context.active_object
    bpy.ops.object.shade_flat() if shading == "flat" else bpy.ops.object.shade_smooth()
    if shading == "auto":
        bpy.ops.object.shade_auto_smooth(angle=np.radians(30))
    _camera(fresh, (3.0, -4.0, 2.5))
    scene = _read(fresh)
    frame = renderer.render(scene, scene.camera.view(W, H), passes=True)
    nor, pos = frame.passes["normal"], frame.passes["position"]
    hit = _erode(np.isfinite(pos[..., 0]))
    dg = bpy.context.evaluated_depsgraph_get()
    me = cube.evaluated_get(dg).data
    # Blender's normal at each pixel: the corner normals of the face it hits, interpolated
    from mathutils.bvhtree import BVHTree

    me.calc_loop_triangles()
    tree = BVHTree.FromPolygons([v.co[:] for v in me.vertices], [lt.vertices[:] for lt in me.loop_triangles])
    cn = np.array([c.vector[:] for c in me.corner_normals])
    errors = []
    for p, n in zip(pos[hit][::7], nor[hit][::7]):
        loc, _fn, index, _d = tree.find_nearest(p.tolist())
        lt = me.loop_triangles[index]
        v = np.array([me.vertices[i].co[:] for i in lt.vertices])
        # barycentric weights of loc in the triangle
        a, b, c = v
        m = np.array([b - a, c - a]).T
        w = np.linalg.lstsq(m, np.array(loc) - a, rcond=None)[0]
        bary = np.array([1 - w.sum(), w[0], w[1]])
        want = bary @ cn[list(lt.loops)]
        want /= np.linalg.norm(want)
        errors.append(np.degrees(np.arccos(np.clip(np.dot(want, n), -1, 1))))
    assert len(errors) > 50 and max(errors) < 1.0, (shading, max(errors))


def _lit_scene(scene, light_type):
    """A floor, a sphere and a cube in diffuse materials under one light; a black world (direct light only)."""
    import bpy

    from shadow_addon.bridge import scene_build

    mats = {
        "Floor": scene_build.material("FloorMat", (0.7, 0.7, 0.7)),
        "Ball": scene_build.material("BallMat", (0.8, 0.25, 0.2)),
        "Box": scene_build.material("BoxMat", (0.2, 0.45, 0.8)),
    }
    _mesh_object(scene, "Floor", bpy.ops.mesh.primitive_plane_add, (0, 0, 0), mats["Floor"], size=8.0)
    ball = _mesh_object(
        scene, "Ball", bpy.ops.mesh.primitive_uv_sphere_add, (-0.9, 0, 0.7), mats["Ball"], radius=0.7, segments=48
    )
    bpy.ops.object.shade_smooth()
    _mesh_object(scene, "Box", bpy.ops.mesh.primitive_cube_add, (1.0, 0.4, 0.5), mats["Box"], size=1.0)
    ball.select_set(False)
    kind = {"point": "POINT", "spot": "SPOT", "sun": "SUN", "area": "AREA"}[light_type]
    data = bpy.data.lights.new("Key", kind)
    if kind == "SUN":
        data.energy, data.angle = 3.0, 0.0
    elif kind == "AREA":
        data.energy, data.shape, data.size, data.size_y = 600.0, "RECTANGLE", 0.3, 0.2
    else:
        data.energy, data.shadow_soft_size = 600.0, 0.0
    if kind == "SPOT":
        data.spot_size, data.spot_blend = np.radians(110.0), 0.1
    key = _link(scene, bpy.data.objects.new("Key", data))
    from mathutils import Vector

    key.location = (1.5, -2.0, 4.0)
    key.rotation_euler = (Vector((0, 0, 0.4)) - key.location).to_track_quat("-Z", "Y").to_euler()
    world = scene_build.world("Black", (0.0, 0.0, 0.0))
    scene.world = world
    _camera(scene, (0.5, -7.0, 4.0), target=(0.0, 0.0, 0.5), lens=40.0)


@pytest.mark.slow
@pytest.mark.parametrize("light_type", ["point", "spot", "sun", "area"])
def test_direct_light_matches_cycles(fresh, renderer, tmp_path, light_type):
    """Per-object mean colour of our frame (exact shadow volumes) within 8 % of Cycles' direct light."""
    _lit_scene(fresh, light_type)
    scene = _read(fresh)
    assert [light.type for light in scene.lights] == [light_type]
    view = scene.camera.view(W, H)
    frame = renderer.render(scene, view, "shadow-volume", passes=True)
    cycles = _render_engine(fresh, "CYCLES", tmp_path, f"cycles_{light_type}", samples=64)
    masks = _solo_masks(renderer, scene, view)
    hit = np.isfinite(frame.passes["position"][..., 0])
    for name in ("Floor", "Ball", "Box"):
        inner = _erode(masks[name]) & hit
        if name == "Floor":
            inner &= ~_erode(masks["Ball"] | masks["Box"])  # the floor where it is seen, not behind them
        ours, theirs = frame.color[inner][:, :3].mean(axis=0), cycles[inner][:, :3].mean(axis=0)
        assert theirs.max() > 0.01, (name, theirs)
        rel = np.abs(ours - theirs).max() / theirs.max()
        print(f"{light_type} {name}: {100 * rel:.2f} % from Cycles")  # shown with pytest -s
        assert rel < 0.08, (light_type, name, ours, theirs, rel)


def test_unreadable_materials_fall_back_with_one_warning_each(fresh, renderer):
    """A missing image file and a shader the toolkit does not read: viewport colours, one warning per material."""
    import bpy

    missing = bpy.data.images.new("Gone", 4, 4)
    missing.source, missing.filepath = "FILE", "//no/such/texture.png"
    missing.reload()
    tex_mat = _material("Missing", (1.0, 1.0, 1.0), viewport=(0.6, 0.2, 0.7))
    tex = tex_mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image = missing
    bsdf = next(n for n in tex_mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    tex_mat.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    glow = bpy.data.materials.new("Glow")
    glow.diffuse_color = (0.1, 0.8, 0.6, 1.0)
    if glow.node_tree is None:
        glow.use_nodes = True
    nodes = glow.node_tree.nodes
    out = next(n for n in nodes if n.type == "OUTPUT_MATERIAL")
    glow.node_tree.links.new(nodes.new("ShaderNodeBsdfTranslucent").outputs[0], out.inputs["Surface"])
    a = _mesh_object(fresh, "A", bpy.ops.mesh.primitive_cube_add, (-1.2, 0, 0), tex_mat, size=1.0)
    b = _mesh_object(fresh, "B", bpy.ops.mesh.primitive_cube_add, (1.2, 0, 0), glow, size=1.0)
    for _ in range(3):  # many instances of the same materials still warn once each
        for src in (a, b):
            dup = src.copy()
            dup.location.z += 1.5 * (_ + 1)
            _link(fresh, dup)
    _camera(fresh, (0.0, -9.0, 2.5), target=(0, 0, 2.0))
    scene = _read(fresh)
    assert len(scene.warnings) == 2, scene.warnings
    assert any("'Missing'" in w and "'Gone'" in w for w in scene.warnings)
    assert any("'Glow'" in w and "Translucent" in w for w in scene.warnings)
    frame = renderer.render(scene, scene.camera.view(W, H), passes=True)
    assert sum("material" in w for w in frame.warnings) == 2  # and "no lights"
    albedo = frame.passes["albedo"]
    masks = _solo_masks(renderer, Scene_with(scene, "A"), scene.camera.view(W, H))
    np.testing.assert_allclose(albedo[_erode(masks["A"])].mean(axis=0), (0.6, 0.2, 0.7), atol=2 / 255)


def Scene_with(scene, name):  # noqa: N802 - reads as a constructor
    from shadow_addon.core.scene import Scene

    return Scene(objects=[o for o in scene.objects if o.name == name], lights=[], camera=scene.camera)


def test_geometry_nodes_instances_render_instanced(fresh, renderer, monkeypatch):
    """A geometry-nodes scatter (Instance on Points on a grid) arrives as one object per instance sharing
    one mesh; the renderer draws them as one instanced object, the same picture as drawn one by one."""
    import bpy

    from shadow_addon.bridge.scene_build import scatter_instances
    from shadow_addon.render import instancing

    bpy.ops.mesh.primitive_uv_sphere_add(segments=12, ring_count=8, radius=0.4, location=(0, 0, -50))
    proto = bpy.context.object
    proto.hide_render = True
    bpy.ops.mesh.primitive_plane_add(size=6, location=(0, 0, 0.5))
    host = bpy.context.object
    scatter_instances(host, proto, 6.0, 6)
    bpy.ops.mesh.primitive_plane_add(size=12)
    bpy.ops.object.light_add(type="SUN", location=(0, 0, 10), rotation=(0.5, 0.3, 0))
    bpy.ops.object.camera_add(location=(0, -9, 7), rotation=(0.9, 0, 0))
    fresh.camera = bpy.context.object

    scene = _read(fresh)
    balls = [o for o in scene.objects if o.name == host.name]
    assert len(balls) == 36 and len({id(o.mesh) for o in balls}) == 1
    view = scene.camera.view(W, H)
    frames = {}
    for min_count in (0, 8):
        monkeypatch.setattr(instancing, "MIN_INSTANCES", min_count)
        renderer.resources.stats.clear()
        frames[min_count] = renderer.render(scene, view, "shadow-map", passes=True)
        stats = renderer.resources.stats
        drawn = stats["gbuffer_instances_drawn"] + stats["gbuffer_instances_culled"]
        assert drawn == (36 if min_count else 0)
    hits = np.isfinite(frames[8].passes["position"][..., 0])
    assert hits.mean() > 0.3
    diff = np.abs(frames[8].color[..., :3] - frames[0].color[..., :3])
    assert float(diff.max()) < 0.02 and float(np.mean(diff.max(axis=-1) > 2e-3)) < 0.002
    np.testing.assert_array_equal(frames[8].passes["visibility"] < 0.5, frames[0].passes["visibility"] < 0.5)
