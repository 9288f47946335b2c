"""Operators (``SHADOWTK_OT_*``) and their menu entries.

Each operator checks its input in ``execute`` and answers bad input with one
``report({'ERROR'}, ...)`` line and ``CANCELLED`` before it changes anything, so the scene
stays as it was and the console shows a message, not a traceback.  Operators that change
data carry ``UNDO``; the renders only add Image datablocks and do not.
"""

from __future__ import annotations

import json
import os

import bpy
import numpy as np
from bpy_extras.io_utils import ImportHelper
from mathutils import Matrix

from ..bridge import scene_build
from ..core.mesh import MeshError, floor_mesh, load_obj
from ..core.scene import (
    CHECKER_COLORS,
    CHECKER_SIZE_RADII,
    FLOOR_SIZE_RADII,
    default_mesh_path,
    default_rig,
    scene_from_mesh,
)
from . import request
from .state import REPORTS

RENDER_IMAGE = "Shadow Toolkit Render"
ERROR_IMAGE = "Shadow Toolkit Error"


# -- building Blender data from core data --------------------------------------------------------


def _link(context, obj) -> None:
    collection = context.collection or context.scene.collection
    collection.objects.link(obj)


def add_floor(context, size: float, square: float, name: str = "ShadowTK Floor") -> bpy.types.Object:
    fm = floor_mesh(size)
    obj = bpy.data.objects.new(name, scene_build.mesh_data(name, fm.positions, fm.triangles))
    obj.shadow_toolkit_checker = square
    obj.data.materials.append(scene_build.material("ShadowTK Checker", CHECKER_COLORS[0], square, CHECKER_COLORS[1]))
    _link(context, obj)
    return obj


def add_light(context, light, name: str) -> bpy.types.Object:
    obj = scene_build.light_object(light, name)
    _link(context, obj)
    return obj


def add_camera(context, spec, name: str = "ShadowTK Camera") -> bpy.types.Object:
    r = context.scene.render
    obj = scene_build.camera_object(spec, r.resolution_x, r.resolution_y, name)
    _link(context, obj)
    return obj


class _AddsObjects:
    """An operator that adds objects to the scene: undoable, only in Object Mode, and what it added is selected."""

    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    def added(self, context, objs, message: str) -> set:
        """Select ``objs`` alone (the first active), report ``message`` and finish."""
        for o in context.view_layer.objects:
            o.select_set(False)
        for o in objs:
            o.select_set(True)
        if objs:
            context.view_layer.objects.active = objs[0]
        self.report({"INFO"}, message)
        return {"FINISHED"}


# -- import ---------------------------------------------------------------------------------------


class SHADOWTK_OT_import_obj(_AddsObjects, bpy.types.Operator, ImportHelper):
    """Import an OBJ file through the toolkit's loader (its own reader, vertices welded at seams); PLY, STL, OFF
    and glTF/GLB too where trimesh is installed"""

    bl_idname = "shadowtk.import_obj"
    bl_label = "Import OBJ (Shadow Toolkit)"

    filename_ext = ".obj"
    filter_glob: bpy.props.StringProperty(default="*.obj", options={"HIDDEN"})
    keep_axes: bpy.props.BoolProperty(
        name="Keep Axes", description="Use the file's axes as they are (no Y-up to Z-up conversion)", default=False
    )
    normalize: bpy.props.BoolProperty(
        name="Normalise",
        description="Scale to bounding-sphere radius 1 and stand on z = 0, as the command line's scenes do",
        default=False,
    )

    def invoke(self, context, event):
        from ..core.mesh_formats import file_patterns

        self.filter_glob = file_patterns()  # *.obj, and the trimesh formats where trimesh imports
        return super().invoke(context, event)

    def execute(self, context):
        path = bpy.path.abspath(self.filepath)
        try:
            mesh, axes = load_obj(path, keep_axes=self.keep_axes)
        except MeshError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if self.normalize:
            from ..core.scene import normalising_matrix

            matrix = normalising_matrix(mesh, axes)[0]
        else:
            matrix = axes
        positions = mesh.positions @ matrix[:3, :3].T + matrix[:3, 3]
        obj = bpy.data.objects.new(mesh.name, scene_build.mesh_data(mesh.name, positions, mesh.triangles))
        _link(context, obj)
        return self.added(context, [obj], f"Imported {mesh.name}: {mesh.report.summary()}")


# -- adding things --------------------------------------------------------------------------------


class SHADOWTK_OT_add_checker_floor(_AddsObjects, bpy.types.Operator):
    """Add the toolkit's checker floor: a square at z = 0 whose checker pattern shows shadow edges"""

    bl_idname = "shadowtk.add_checker_floor"
    bl_label = "Checker Floor"

    size: bpy.props.FloatProperty(name="Size", description="Side of the floor", default=10.0, min=1e-3)
    square: bpy.props.FloatProperty(
        name="Checker Size", description="Side of one checker square", default=0.5, min=1e-3
    )

    def execute(self, context):
        obj = add_floor(context, self.size, self.square)
        size = f"{self.size:g} x {self.size:g}, squares of {self.square:g}"
        return self.added(context, [obj], f"Added {obj.name} ({size})")


class SHADOWTK_OT_add_demo_scene(_AddsObjects, bpy.types.Operator):
    """Add the original project's scene: a dodecahedron on a checker floor, three coloured lights and a camera"""

    bl_idname = "shadowtk.add_demo_scene"
    bl_label = "Shadow Demo Scene"

    light_type: bpy.props.EnumProperty(
        name="Lights",
        items=(("spot", "Spot", "Spot lights"), ("point", "Point", "Point lights"), ("sun", "Sun", "Sun lights")),
        default="spot",
    )
    lights: bpy.props.IntProperty(name="Count", description="Number of coloured lights", default=3, min=0, max=8)

    def execute(self, context):
        try:
            mesh, axes = load_obj(default_mesh_path())
        except MeshError as exc:
            self.report({"ERROR"}, f"the demo mesh is missing: {exc}")
            return {"CANCELLED"}
        demo = scene_from_mesh(mesh, axes, n_lights=self.lights)
        demo.lights = default_rig(self.lights, demo.center, demo.radius, type=self.light_type)
        made = []
        shape = demo.objects[0]
        obj = bpy.data.objects.new(
            "ShadowTK Dodecahedron", scene_build.mesh_data("Dodecahedron", mesh.positions, mesh.triangles)
        )
        obj.matrix_world = Matrix(shape.matrix.tolist())
        _link(context, obj)
        made.append(obj)
        made.append(add_floor(context, FLOOR_SIZE_RADII * demo.radius, CHECKER_SIZE_RADII * demo.radius))
        for i, light in enumerate(demo.lights):
            made.append(add_light(context, light, f"ShadowTK Light {i + 1}"))
        cam = add_camera(context, demo.camera)
        made.append(cam)
        context.scene.camera = cam
        # the toolkit's ambient term comes from the world: give the demo the command line's ambient
        context.scene.world = scene_build.world("ShadowTK World", demo.ambient)
        return self.added(
            context,
            made[:1],
            f"Added the demo scene: dodecahedron, checker floor, {len(demo.lights)} lights, camera, "
            "and a world 'ShadowTK World' (the scene's world now) for the ambient light",
        )


# -- checking meshes ------------------------------------------------------------------------------


def edge_face_counts(me: bpy.types.Mesh) -> np.ndarray:
    """Faces per Blender edge, counted on the welded surface (seam duplicates merged), (E,).

    An edge inside an n-gon's triangle fan is no Blender edge; a wire edge has 0 faces."""
    from ..core.mesh import TriMesh, weld_index

    me.calc_loop_triangles()
    co = np.empty(len(me.vertices) * 3, np.float64)
    me.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    tri = np.empty(len(me.loop_triangles) * 3, np.int32)
    me.loop_triangles.foreach_get("vertices", tri)
    ev = np.empty(len(me.edges) * 2, np.int32)
    me.edges.foreach_get("vertices", ev)
    first, remap = weld_index(co)
    welded = TriMesh(co[first], remap[tri.reshape(-1, 3)])
    return welded.edge_face_count(remap[ev.reshape(-1, 2)])


def select_edges(obj, edges: np.ndarray) -> None:
    """Enter Edit Mode with exactly the flagged edges (and their vertices) selected.

    Written through bmesh: ``MeshEdge.select`` via ``foreach_set`` crashes Blender 5.0 on
    meshes whose selection attributes do not exist yet (any mesh built from arrays).
    """
    import bmesh

    bpy.ops.object.mode_set(mode="EDIT")
    bpy.context.tool_settings.mesh_select_mode = (False, True, False)
    bm = bmesh.from_edit_mesh(obj.data)
    for f in bm.faces:
        f.select_set(False)
    for e in bm.edges:
        e.select_set(False)
    bm.edges.ensure_lookup_table()
    for i in np.flatnonzero(edges).tolist():
        bm.edges[i].select_set(True)
    bm.select_flush_mode()
    bmesh.update_edit_mesh(obj.data, loop_triangles=False, destructive=False)


class SHADOWTK_OT_check_mesh(bpy.types.Operator):
    """Select the open edges (one face) and non-manifold edges (three or more faces) of the active mesh, in Edit Mode"""

    bl_idname = "shadowtk.check_mesh"
    bl_label = "Check Mesh"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.mode in ("OBJECT", "EDIT_MESH")

    def execute(self, context):
        obj = context.active_object
        if obj is None:
            self.report({"ERROR"}, "Check Mesh: no active object (select a mesh object)")
            return {"CANCELLED"}
        if obj.type != "MESH":
            self.report({"ERROR"}, f"Check Mesh: the active object {obj.name!r} is a {obj.type.lower()}, not a mesh")
            return {"CANCELLED"}
        if context.mode == "EDIT_MESH":
            bpy.ops.object.mode_set(mode="OBJECT")
        me = obj.data
        counts = edge_face_counts(me)
        bad = (counts == 1) | (counts > 2)
        select_edges(obj, bad)
        n_open, n_nm = int(np.count_nonzero(counts == 1)), int(np.count_nonzero(counts > 2))
        REPORTS.forget(obj.name)
        if n_open or n_nm:
            self.report({"WARNING"}, f"{obj.name}: {n_open} open and {n_nm} non-manifold edges selected")
        else:
            self.report({"INFO"}, f"{obj.name}: closed, nothing selected")
        return {"FINISHED"}


class SHADOWTK_OT_mesh_report(bpy.types.Operator):
    """Compute the manifold report of the active object now (large meshes are not reported automatically)"""

    bl_idname = "shadowtk.mesh_report"
    bl_label = "Compute Mesh Report"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        return context.active_object is not None

    def execute(self, context):
        obj = context.active_object
        if obj.type != "MESH":
            self.report({"ERROR"}, f"the active object {obj.name!r} is not a mesh")
            return {"CANCELLED"}
        report = REPORTS.get(obj, context.evaluated_depsgraph_get(), compute=True)
        if report is None:
            self.report({"ERROR"}, f"{obj.name}: no triangles")
            return {"CANCELLED"}
        self.report({"INFO"}, f"{obj.name}: {report.summary()}")
        return {"FINISHED"}


# -- renders ----------------------------------------------------------------------------------------


def prepare_render(op, context, scale: float = 1.0):
    """The :class:`~.request.RenderRequest` of the active camera, or None after an error report."""
    try:
        return request.build(context.scene, context.evaluated_depsgraph_get(), scale=scale, require_objects=True)
    except request.RequestError as exc:
        op.report({"ERROR"}, str(exc))
        return None


def _renderer():
    from ..render.renderer import Renderer

    return Renderer()


def image_from_rgba(name: str, rgba: np.ndarray, linear: bool = True) -> bpy.types.Image:
    """Write (H, W, 4) float (row 0 at the top) into an Image datablock, made or resized as needed."""
    h, w = rgba.shape[:2]
    img = bpy.data.images.get(name)
    if img is not None and (tuple(img.size) != (w, h) or not img.is_float):
        bpy.data.images.remove(img)
        img = None
    if img is None:
        img = bpy.data.images.new(name, w, h, alpha=True, float_buffer=True)
    if linear:
        for cs in ("Linear Rec.709", "Linear"):
            try:
                img.colorspace_settings.name = cs
                break
            except TypeError:
                continue
    else:
        img.colorspace_settings.name = "sRGB"
    pixels = np.array(rgba[::-1], dtype=np.float32)
    pixels[..., 3] = np.maximum(pixels[..., 3], 0.0)  # a holdout's -1 marker (Frame.color) is alpha 0
    img.pixels.foreach_set(pixels.ravel())
    img.update()
    return img


def show_image(context, img) -> None:
    """Show ``img`` in an Image Editor: the window's first one, else a new window (not headless)."""
    if bpy.app.background:
        return
    screen = getattr(context, "screen", None)
    for area in screen.areas if screen is not None else ():
        if area.type == "IMAGE_EDITOR":
            area.spaces.active.image = img
            area.tag_redraw()
            return
    try:  # as Blender's own render view does: a new window holding an Image Editor
        before = set(w.as_pointer() for w in context.window_manager.windows)
        bpy.ops.wm.window_new()
        window = next(w for w in context.window_manager.windows if w.as_pointer() not in before)
        area = window.screen.areas[0]
        area.type = "IMAGE_EDITOR"
        area.spaces.active.image = img
    except (RuntimeError, StopIteration):
        pass  # no window to open (a script context): the image is in bpy.data all the same


class SHADOWTK_OT_render_image(bpy.types.Operator):
    """Render the active camera at the scene's resolution with the current technique into an Image"""

    bl_idname = "shadowtk.render_image"
    bl_label = "Render Image"
    bl_options = {"REGISTER"}

    def execute(self, context):
        req = prepare_render(self, context)
        if req is None:
            return {"CANCELLED"}
        view = req.view
        settings = context.scene.shadow_toolkit
        try:
            with _renderer() as renderer:
                frame = req.render(renderer)
        except Exception as exc:  # noqa: BLE001 - a failed GPU render is reported, not raised
            self.report({"ERROR"}, f"render failed: {request.first_line(exc)}")
            return {"CANCELLED"}
        img = image_from_rgba(RENDER_IMAGE, frame.color)
        img["shadow_toolkit"] = json.dumps(
            {"technique": frame.technique, "timings_ms": frame.timings, "warnings": frame.warnings}
        )
        show_image(context, img)
        for w in frame.warnings:
            self.report({"WARNING"}, w)
        message = f"Rendered {view.width}x{view.height} with {frame.technique} in {frame.timings['total']:.0f} ms"
        if settings.save_render:
            from ..output.files import write_png

            path = bpy.path.abspath(settings.render_path)
            try:
                os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
                write_png(path, frame.srgb8())
            except OSError as exc:
                self.report({"ERROR"}, f"{path}: cannot write the PNG ({exc.strerror})")
                return {"CANCELLED"}
            message += f", saved {path}"
        self.report({"INFO"}, message)
        return {"FINISHED"}


class SHADOWTK_OT_compare_reference(bpy.types.Operator):
    """Render the current technique and the ray-traced ground truth; report error figures and make a heat map"""

    bl_idname = "shadowtk.compare_reference"
    bl_label = "Compare with Reference"
    bl_options = {"REGISTER"}

    scale: bpy.props.FloatProperty(
        name="Scale",
        description="Share of the scene resolution to compare at (the reference casts rays on the CPU)",
        default=0.5,
        min=0.05,
        max=1.0,
        subtype="FACTOR",
    )

    def execute(self, context):
        settings = context.scene.shadow_toolkit
        if settings.technique == "none":
            self.report({"ERROR"}, "technique None has no shadows or AO to compare: pick a technique")
            return {"CANCELLED"}
        req = prepare_render(self, context, self.scale)
        if req is None:
            return {"CANCELLED"}
        from ..reference.compare import compare_frame, signed_heat_map

        try:
            with _renderer() as renderer:
                frame = req.render(renderer, passes=True)
        except Exception as exc:  # noqa: BLE001
            self.report({"ERROR"}, f"render failed: {request.first_line(exc)}")
            return {"CANCELLED"}
        result = compare_frame(req.scene, frame, req.names, ao_rays=settings.compare_ao_rays)
        for w in result.warnings:
            self.report({"WARNING"}, w)
        img = image_from_rgba(ERROR_IMAGE, signed_heat_map(result.error, result.hit, frame.color))
        img["figures"] = json.dumps(result.figures)
        show_image(context, img)
        if not result.lines:
            self.report({"WARNING"}, "nothing to compare: the scene has no lights and the technique makes no AO")
            return {"FINISHED"}
        self.report({"INFO"}, f"{frame.technique} vs ray-traced reference: " + "; ".join(result.lines))
        return {"FINISHED"}


def last_figures() -> dict | None:
    img = bpy.data.images.get(ERROR_IMAGE)
    if img is None or "figures" not in img:
        return None
    try:
        return json.loads(img["figures"])
    except (TypeError, ValueError):
        return None


# -- menus ------------------------------------------------------------------------------------------


def menu_import(self, context):
    self.layout.operator(SHADOWTK_OT_import_obj.bl_idname, text="OBJ (Shadow Toolkit) (.obj)")


def menu_add(self, context):
    self.layout.separator()
    self.layout.operator(SHADOWTK_OT_add_checker_floor.bl_idname, icon="MESH_GRID")
    self.layout.operator(SHADOWTK_OT_add_demo_scene.bl_idname, icon="LIGHT_SPOT")


def menu_check(self, context):
    self.layout.separator()
    self.layout.operator(SHADOWTK_OT_check_mesh.bl_idname, text="Open && Non-Manifold Edges (Shadow Toolkit)")


def menu_render(self, context):
    self.layout.separator()
    self.layout.operator(SHADOWTK_OT_render_image.bl_idname, text="Render Image (Shadow Toolkit)")
    self.layout.operator(SHADOWTK_OT_compare_reference.bl_idname, text="Compare with Reference (Shadow Toolkit)")


MENUS = (
    ("TOPBAR_MT_file_import", menu_import),
    ("VIEW3D_MT_add", menu_add),
    ("VIEW3D_MT_edit_mesh_select_by_trait", menu_check),
    ("VIEW3D_MT_object", menu_check),
    ("TOPBAR_MT_render", menu_render),
)

classes = (
    SHADOWTK_OT_import_obj,
    SHADOWTK_OT_add_checker_floor,
    SHADOWTK_OT_add_demo_scene,
    SHADOWTK_OT_check_mesh,
    SHADOWTK_OT_mesh_report,
    SHADOWTK_OT_render_image,
    SHADOWTK_OT_compare_reference,
)


def register_menus() -> None:
    for menu, fn in MENUS:
        getattr(bpy.types, menu).append(fn)


def unregister_menus() -> None:
    for menu, fn in reversed(MENUS):
        getattr(bpy.types, menu).remove(fn)
