"""Sidebar panel in the 3D viewport (N panel, "Shadows" tab)."""

from __future__ import annotations

import bpy


class SHADOWTK_PT_main(bpy.types.Panel):
    bl_label = "Shadow & AO Toolkit"
    bl_idname = "SHADOWTK_PT_main"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Shadows"

    def draw(self, context):
        settings = context.scene.shadow_toolkit
        self.layout.prop(settings, "technique")


classes = (SHADOWTK_PT_main,)
