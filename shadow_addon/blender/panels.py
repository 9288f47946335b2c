"""Sidebar panel in the 3D viewport (N panel, "Shadows" tab) and its collapsible sub-panels.

``draw()`` only reads properties and caches: the mesh report comes from
:data:`state.REPORTS` (computed once per geometry change, and above REPORT_AUTO_TRIANGLES
only on request), the comparison figures from the error image's custom property.
Technique sub-panels are generated from the technique registry, one per technique.
"""

from __future__ import annotations

import bpy

from . import operators, properties, state
from .state import REPORTS

MODE_LINES = {
    "SHADOWS": "Shadows over Blender: your Solid/Material view, darkened by the toolkit's shadows and AO",
    "REPLACE": "Replace: the toolkit's own picture, covering Blender's drawing beneath it",
}
"""The panel's one line per Live Overlay mode."""


REPORT_AUTO_TRIANGLES = 500_000
"""Meshes up to this size get their mesh report computed as soon as they are selected; larger ones on
request (Compute Mesh Report), so selecting a huge mesh never stalls the interface."""


class _Sidebar:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Shadows"


class _SubPanel(_Sidebar):
    """A sidebar panel inside the main one, closed until opened."""

    bl_parent_id = "SHADOWTK_PT_main"
    bl_options = {"DEFAULT_CLOSED"}


def _switched_prop(row, data, switch: str, prop: str, align: bool = False, **switch_args) -> None:
    """Boolean property ``switch`` and, beside it in ``row``, ``prop`` (no label) greyed out while it is off."""
    row.prop(data, switch, **switch_args)
    sub = row.row(align=align)
    sub.active = getattr(data, switch)
    sub.prop(data, prop, text="")


class SHADOWTK_PT_main(_Sidebar, bpy.types.Panel):
    bl_label = "Shadow & AO Toolkit"
    bl_idname = "SHADOWTK_PT_main"

    def draw(self, context):
        settings = context.scene.shadow_toolkit
        layout = self.layout
        layout.prop(settings, "technique")
        row = layout.row(align=True)
        _switched_prop(row, settings, "overlay", "overlay_opacity", align=True, toggle=True, icon="OVERLAY")
        if settings.overlay:
            col = layout.column(align=True)
            col.row(align=True).prop(settings, "overlay_mode", expand=True)
            col.label(text=MODE_LINES["SHADOWS"], icon="SHADING_SOLID")
            col.label(text=MODE_LINES["REPLACE"], icon="IMAGE_RGB")
            col.prop(settings, "navigate_scale")
        if settings.overlay and state.STATE.error:
            box = layout.box()
            box.alert = True
            box.label(text=state.STATE.error, icon="ERROR")
        col = layout.column(align=True)
        col.operator(operators.SHADOWTK_OT_render_image.bl_idname, icon="RENDER_STILL")
        col.operator(operators.SHADOWTK_OT_compare_reference.bl_idname, icon="GRAPH")
        col = layout.column(align=True)
        col.operator(operators.SHADOWTK_OT_add_demo_scene.bl_idname, text="Add Demo Scene", icon="LIGHT_SPOT")
        col.operator(operators.SHADOWTK_OT_add_checker_floor.bl_idname, text="Add Checker Floor", icon="MESH_GRID")
        col.operator(operators.SHADOWTK_OT_import_obj.bl_idname, text="Import OBJ", icon="IMPORT")


class SHADOWTK_PT_lights(_SubPanel, bpy.types.Panel):
    bl_label = "Lights"
    bl_idname = "SHADOWTK_PT_lights"

    def draw(self, context):
        layout = self.layout
        lights = [o for o in context.scene.objects if o.type == "LIGHT"]
        if not lights:
            layout.label(text="No lights: renders show ambient light only", icon="INFO")
            return
        col = layout.column(align=True)
        for obj in lights:
            row = col.row(align=True)
            row.prop(obj, "shadow_toolkit_use", text="")
            icon = {"SUN": "LIGHT_SUN", "SPOT": "LIGHT_SPOT", "POINT": "LIGHT_POINT"}.get(obj.data.type, "LIGHT_AREA")
            row.label(text=obj.name, icon=icon)
            if not getattr(obj.data, "use_shadow", True):
                row.label(text="no shadow", icon="INFO")


def _draw_report(layout, report) -> None:
    col = layout.column(align=True)
    col.label(
        text="Closed (2-manifold)" if report.closed else "Open / non-manifold",
        icon="CHECKMARK" if report.closed else "ERROR",
    )
    col.label(text=f"Triangles: {report.triangles:,}   Vertices: {report.vertices:,}")
    col.label(text=f"Open edges: {report.open_edges:,}")
    col.label(text=f"Non-manifold edges: {report.nonmanifold_edges:,}")
    col.label(text=f"Degenerate triangles: {report.degenerate_triangles:,}")


class SHADOWTK_PT_mesh(_SubPanel, bpy.types.Panel):
    bl_label = "Mesh Report"
    bl_idname = "SHADOWTK_PT_mesh"

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        if obj is None or obj.type != "MESH":
            layout.label(text="Select a mesh object", icon="INFO")
            return
        layout.label(text=obj.name, icon="MESH_DATA")
        report = REPORTS.cached(obj.name)
        if report is ... and context.mode == "OBJECT":
            me = obj.data
            triangles = len(me.loops) - 2 * len(me.polygons)  # exact for polygons, no loop needed
            if triangles <= REPORT_AUTO_TRIANGLES:
                report = REPORTS.get(obj, context.evaluated_depsgraph_get())
        if report is ...:
            layout.operator(operators.SHADOWTK_OT_mesh_report.bl_idname, icon="FILE_REFRESH")
        elif report is None:
            layout.label(text="No triangles", icon="ERROR")
        else:
            _draw_report(layout, report)
        layout.prop(obj, "shadow_toolkit_checker")
        layout.operator(operators.SHADOWTK_OT_check_mesh.bl_idname, icon="SELECT_SET")


class SHADOWTK_PT_output(_SubPanel, bpy.types.Panel):
    bl_label = "Render & Compare"
    bl_idname = "SHADOWTK_PT_output"

    def draw(self, context):
        settings = context.scene.shadow_toolkit
        layout = self.layout
        layout.prop(settings, "save_render")
        row = layout.row()
        row.active = settings.save_render
        row.prop(settings, "render_path", text="")
        layout.prop(settings, "max_triangles")
        layout.prop(settings, "compare_ao_rays")
        figures = operators.last_figures()
        if figures:
            box = layout.box()
            box.label(text=f"{figures['technique']} vs reference ({figures['width']}x{figures['height']})")
            for i, m in enumerate(figures.get("lights", [])):
                box.label(
                    text=f"Light {i + 1}: {100 * m['mismatch']:.2f}%, interior {100 * m['interior_mismatch']:.2f}%"
                )
            if "ao" in figures:
                box.label(text=f"AO: MAE {figures['ao']['mae']:.3f}, r {figures['ao']['correlation']:.3f}")


class SHADOWTK_PT_render_engine(bpy.types.Panel):
    """Render Properties when the Shadow Toolkit engine is selected: what F12 will use."""

    bl_label = "Shadow Toolkit"
    bl_idname = "SHADOWTK_PT_render_engine"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"

    @classmethod
    def poll(cls, context):
        return context.scene.render.engine == "SHADOW_TOOLKIT"

    def draw(self, context):
        settings = context.scene.shadow_toolkit
        self.layout.prop(settings, "technique")
        self.layout.prop(settings, "max_triangles")
        # Blender keeps the engine and its render depsgraph between background renders (blender -b, bpy); in a
        # window each F12 renders in a GPU context of its own, which Blender does not let persist
        self.layout.prop(context.scene.render, "use_persistent_data", text="Persistent Data (background renders)")
        self.layout.label(text="Technique settings: 3D View > Sidebar > Shadows", icon="INFO")


def _technique_panel(name: str) -> type:
    """A collapsible sub-panel with every setting of technique ``name``."""

    def draw(self, context):
        settings = context.scene.shadow_toolkit
        group = properties.technique_group(settings, name)
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.active = name in settings.technique.split("+")
        for spec in properties.technique_specs(name).values():
            if spec["use"] is not None:
                _switched_prop(layout.row(heading=spec["label"]), group, spec["use"], spec["prop"], text="")
            else:
                layout.prop(group, spec["prop"])

    ident = properties._enum_identifier(name)
    return type(
        f"SHADOWTK_PT_technique_{ident}",
        (_SubPanel, bpy.types.Panel),
        {
            "bl_label": name.replace("-", " ").title(),
            "bl_idname": f"SHADOWTK_PT_technique_{ident}",
            "draw": draw,
            "__doc__": f"Settings of the {name} technique",
        },
    )


def build_classes() -> tuple[type, ...]:
    """Main panel, one sub-panel per registered technique, then lights, mesh and output."""
    techniques = tuple(_technique_panel(n) for n in sorted(state.SPECS))
    return (
        SHADOWTK_PT_main,
        *techniques,
        SHADOWTK_PT_lights,
        SHADOWTK_PT_mesh,
        SHADOWTK_PT_output,
        SHADOWTK_PT_render_engine,
    )
