"""F12 keeps its work: the render engine's renderer and mesh caches stay from render to render.

One child process (this file with ``--child``) installs the zip as a user would and presses F12
(``bpy.ops.render.render``) again and again on a scene of 40 distinct objects, changing one thing
between renders; after each it records the job's counts (``state.RENDER_JOB.last``: meshes read,
fingerprints taken, batches built) and the picture, and renders the same scene once more with
everything freed first (a fresh render, as before this cache existed) to compare.

What each change must cost: nothing changed -> 0 mesh reads, 0 batches; one object moved -> 0
reads; one mesh edited (data API, or in Edit Mode) -> exactly 1 read; an object deleted, added,
hidden; a material colour, the world colour and a light's power changed -> the next picture shows it;
undo -> verified by fingerprints; file load -> everything freed.  In every case the picture equals
the fresh render's.

The whole session runs twice: as Blender renders by default (a new engine and render depsgraph
each F12) and with Render > Performance > Persistent Data on, where Blender keeps the engine and
its depsgraph between renders (in background mode the engine asks for no GPU context of its own,
which is what lets Blender keep them) and updates that depsgraph itself.
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np
import pytest
from conftest import no_error, recorder

PKG = "bl_ext.user_default.shadow_toolkit"
W, H = 96, 72


def _child(zip_path: str, out_dir: str, persistent: str = "0") -> None:
    import importlib

    import bpy

    bmesh = importlib.import_module("bmesh")  # after bpy: it exists only once Blender is loaded

    rec: dict = {"errors": {}, "steps": {}}
    check = recorder(rec)
    assert bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True) == {
        "FINISHED"
    }
    state = importlib.import_module(PKG + ".shadow_addon.blender.state")

    def pixels() -> np.ndarray:
        img = bpy.data.images["Render Result"]
        path = os.path.join(out_dir, "px.exr")
        img.save_render(path)
        loaded = bpy.data.images.load(path)
        out = np.array(loaded.pixels[:], np.float32)
        bpy.data.images.remove(loaded)
        return out

    def f12(label: str) -> None:
        """Render, record the job's counts, and compare with a fresh render of the same scene."""
        bpy.ops.render.render()
        kept = pixels()
        job = {k: v for k, v in state.RENDER_JOB.last.items() if v}
        state.RENDER_JOB.free()
        bpy.ops.render.render()
        fresh = pixels()
        fresh_job = dict(state.RENDER_JOB.last)
        rec["steps"][label] = {
            "job": job,
            "fresh_reads": fresh_job.get("mesh_reads", 0),
            "max_diff": float(np.abs(kept - fresh).max()),
            "mean": float(kept.mean()),
        }
        np.save(os.path.join(out_dir, f"{label}.npy"), kept)
        bpy.ops.render.render()  # warm the cache again for the next step (counts not recorded)

    @check("scene")
    def _():
        for o in list(bpy.data.objects):
            bpy.data.objects.remove(o)
        s = bpy.context.scene
        s.render.resolution_x, s.render.resolution_y, s.render.resolution_percentage = W, H, 100
        s.render.engine = "SHADOW_TOOLKIT"
        s.render.use_persistent_data = persistent == "1"
        s.render.image_settings.file_format = "OPEN_EXR"
        s.shadow_toolkit.technique = "shadow-map"
        rng = np.random.default_rng(3)
        mat = bpy.data.materials.new("Paint")
        mat.use_nodes = True
        mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.2, 0.6, 0.9, 1.0)
        for i in range(40):
            bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=1, radius=0.35, location=(*rng.uniform(-3, 3, 2), 0.4))
            ob = bpy.context.object
            ob.name = f"ob{i:02d}"
            if i % 2:
                ob.data.materials.append(mat)
        bpy.ops.mesh.primitive_plane_add(size=12)
        bpy.ops.object.light_add(type="SUN", location=(0, 0, 6), rotation=(0.4, 0.2, 0))
        bpy.ops.object.camera_add(location=(0, -9, 6), rotation=(1.0, 0, 0))
        s.camera = bpy.context.object
        world = s.world or bpy.data.worlds.new("World")
        s.world = world
        world.use_nodes = True
        bpy.ops.render.render()  # the first render reads everything
        rec["first"] = dict(state.RENDER_JOB.last)
        bpy.ops.render.render()
        for again in ("third", "fourth"):
            bpy.ops.render.render()
            rec[again] = dict(state.RENDER_JOB.last)

    @check("unchanged")
    def _():
        f12("unchanged")

    @check("moved")
    def _():
        bpy.data.objects["ob03"].location.x += 0.8
        f12("moved")

    @check("edited")
    def _():
        me = bpy.data.objects["ob05"].data
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", co)
        me.vertices.foreach_set("co", (co.reshape(-1, 3) * (1.6, 1.6, 1.0)).ravel())
        me.update()
        f12("edited")

    @check("edit_mode")
    def _():
        ob = bpy.data.objects["ob07"]
        bpy.context.view_layer.objects.active = ob
        bpy.ops.object.mode_set(mode="EDIT")
        bm = bmesh.from_edit_mesh(ob.data)
        for v in bm.verts:
            v.co.z += 0.5
        bmesh.update_edit_mesh(ob.data)
        f12("edit_mode")  # F12 while still in Edit Mode
        bpy.ops.object.mode_set(mode="OBJECT")  # writes the edit mesh back: a geometry update
        bpy.ops.render.render()

    @check("deleted")
    def _():
        bpy.data.objects.remove(bpy.data.objects["ob09"])
        f12("deleted")

    @check("added")
    def _():
        bpy.ops.mesh.primitive_cube_add(size=0.6, location=(0.5, 0.5, 0.3))
        bpy.context.object.name = "added"
        f12("added")

    @check("hidden")
    def _():
        bpy.data.objects["ob11"].hide_render = True
        f12("hidden")

    @check("material")
    def _():
        nodes = bpy.data.materials["Paint"].node_tree.nodes
        nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.9, 0.1, 0.1, 1.0)
        f12("material")

    @check("world_light")
    def _():
        bg = bpy.context.scene.world.node_tree.nodes["Background"]
        bg.inputs["Color"].default_value = (0.3, 0.25, 0.2, 1.0)
        next(o for o in bpy.data.objects if o.type == "LIGHT").data.energy *= 0.5
        f12("world_light")

    @check("undo")
    def _():
        y = bpy.data.objects["ob13"].location.y
        bpy.ops.ed.undo_push(message="before")
        bpy.data.objects["ob13"].location.y += 0.7
        bpy.ops.ed.undo_push(message="moved")
        bpy.ops.render.render()
        bpy.ops.ed.undo()
        rec["undo_location_restored"] = abs(bpy.data.objects["ob13"].location.y - y) < 1e-6
        f12("undo")

    @check("file_load")
    def _():
        path = os.path.join(out_dir, "scene.blend")
        bpy.ops.wm.save_as_mainfile(filepath=path)
        bpy.ops.render.render()
        rec["held_before_load"] = len(state.RENDER_JOB) + sum(len(c) for c in state.RENDER_JOB.syncs.values())
        bpy.ops.wm.open_mainfile(filepath=path)
        rec["held_after_load"] = len(state.RENDER_JOB) + len(state.RENDER_JOB.syncs)
        bpy.ops.render.render()
        rec["after_load"] = dict(state.RENDER_JOB.last)

    with open(os.path.join(out_dir, "record.json"), "w") as fh:
        json.dump(rec, fh, indent=1, default=str)


# -- the tests ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    """Both child sessions: {False: new depsgraph each F12, True: Persistent Data} -> (record, out folder)."""
    from conftest import run_installed_child

    out = {}
    for persistent in (False, True):
        proc, folder, rec = run_installed_child(
            __file__, "engine_persist", tmp_path_factory, "1" if persistent else "0"
        )
        assert proc.returncode == 0 and rec is not None, proc.stdout[-4000:] + proc.stderr[-4000:]
        no_error(rec, "scene")
        rec["persistent"] = persistent
        out[persistent] = (rec, str(folder))
    return out


@pytest.fixture(params=[False, True], ids=["new-depsgraph", "persistent-data"])
def session(request, sessions):
    return sessions[request.param]


def _step(session, label):
    rec, out = session
    no_error(rec, label)
    step = rec["steps"][label]
    assert step["fresh_reads"] >= 40  # the fresh render really read the scene afresh
    assert step["max_diff"] <= 1e-6, f"{label}: kept cache renders differently from a fresh render"
    return step, np.load(os.path.join(out, f"{label}.npy"))


def test_first_render_reads_everything(session):
    rec, _ = session
    assert rec["first"]["mesh_reads"] == 41  # the spheres are alike: their batches are shared by content
    # the floor's batch, and the spheres' one (drawn instanced, render/instancing.py: an indexed batch)
    assert rec["first"]["gbuffer_batch_built"] + rec["first"].get("gbuffer_indexed_batch_built", 0) >= 2


def test_unchanged_second_f12_reads_no_mesh_and_builds_no_batch(session):
    step, _ = _step(session, "unchanged")
    job = step["job"]
    assert job.get("mesh_reads", 0) == 0 and job.get("fingerprints", 0) == 0
    assert not any(k.endswith("_built") for k in job), job
    assert job.get("renderers_made", 0) == 0 and job["frames"] == 1


def test_persistent_data_keeps_the_engine(session):
    """With Persistent Data Blender renders again on the engine it kept (and its depsgraph); without, on a new one."""
    rec, _ = session
    job = _step(session, "unchanged")[0]["job"]
    moved = _step(session, "moved")[0]["job"]
    if rec["persistent"]:
        assert job.get("engines_kept") == 1 and "engines_new" not in job, job
        assert moved.get("engines_kept") == 1, moved
    else:
        assert job.get("engines_new") == 1 and "engines_kept" not in job, job


STEPS = ("unchanged", "moved", "edited", "edit_mode", "deleted", "added", "hidden", "material", "world_light", "undo")


def test_persistent_data_renders_what_a_new_depsgraph_renders(sessions):
    """Every step's picture with Blender's kept depsgraph equals the one from a depsgraph built afresh
    (Edit Mode included: the kept depsgraph's meshes came back with short UV maps, read whole instead)."""
    for label in STEPS:
        new, kept = (np.load(os.path.join(sessions[p][1], f"{label}.npy")) for p in (False, True))
        assert np.abs(new - kept).max() <= 1e-6, label


def test_moving_one_object_costs_a_matrix(session):
    step, img = _step(session, "moved")
    _, before = _step(session, "unchanged")
    assert step["job"].get("mesh_reads", 0) == 0 and step["job"].get("fingerprints", 0) == 0
    assert np.abs(img - before).max() > 0.05  # the move shows


@pytest.mark.parametrize("label", ["edited", "edit_mode"])
def test_one_edited_mesh_is_read_again(session, label):
    step, _ = _step(session, label)
    assert step["job"].get("mesh_reads", 0) == 1, step["job"]
    built = step["job"].get("gbuffer_batch_built", 0)
    assert built == 1, step["job"]


@pytest.mark.parametrize("label", ["deleted", "added", "hidden"])
def test_objects_deleted_added_hidden(session, label):
    step, _ = _step(session, label)
    assert step["job"].get("mesh_reads", 0) == (1 if label == "added" else 0), step["job"]


@pytest.mark.parametrize("label", ["material", "world_light"])
def test_shading_edits_show_on_the_next_f12(session, label):
    step, img = _step(session, label)
    previous = {"material": "hidden", "world_light": "material"}[label]
    _, before = _step(session, previous)
    assert np.abs(img - before).max() > 0.05  # the edit shows
    assert step["job"].get("mesh_reads", 0) == 0


def test_undo_is_verified_by_fingerprints(session):
    rec, _ = session
    assert rec["undo_location_restored"]  # the undo really happened
    step, _ = _step(session, "undo")
    assert step["job"].get("fingerprints", 0) >= 40  # every mesh checked, not trusted blindly


def test_file_load_frees_everything(session):
    rec, _ = session
    no_error(rec, "file_load")
    assert rec["held_before_load"] > 1
    assert rec["held_after_load"] == 0
    assert rec["after_load"]["mesh_reads"] >= 40 and rec["after_load"]["renderers_made"] == 1


if __name__ == "__main__" and len(sys.argv) in (4, 5) and sys.argv[1] == "--child":
    _child(*sys.argv[2:])


def test_a_kept_depsgraph_keeps_the_scene_and_places_moved_objects_anew(session):
    """With Persistent Data the render depsgraph's updates say what changed (bridge/incremental.py): an unchanged
    F12 takes the last core scene as it is and a move patches its matrix, without walking the objects; every
    other step reads the scene afresh, and without Persistent Data every F12 does."""
    rec, _ = session
    jobs = {label: _step(session, label)[0]["job"] for label in STEPS}
    if rec["persistent"]:
        for again in ("third", "fourth"):  # F12 after unchanged F12: each takes the kept scene, none reads it
            counts = {k: v for k, v in rec[again].items() if k.startswith("scenes_")}
            assert counts.get("scenes_kept") == 1 and not counts.get("scenes_read"), (again, counts)
        assert jobs["unchanged"].get("scenes_kept") == 1 and "scenes_read" not in jobs["unchanged"], jobs["unchanged"]
        assert jobs["moved"].get("scenes_patched") == 1 and "scenes_read" not in jobs["moved"], jobs["moved"]
        rest = STEPS[2:]
    else:
        rest = STEPS
    for label in rest:
        job = jobs[label]
        assert job.get("scenes_read") == 1 and not job.get("scenes_kept") and not job.get("scenes_patched"), (
            label,
            job,
        )
