"""Scene-level settings of the toolkit, stored in ``Scene.shadow_toolkit``."""

from __future__ import annotations

import bpy

TECHNIQUE_ITEMS = (
    ("none", "None", "Bare lit render: Lambert shading and ambient, no shadows or AO"),
    ("shadow-map", "Shadow Map", "Depth maps per light, filtered: fast, approximate"),
    ("shadow-volume", "Shadow Volume", "Silhouette extrusion and z-fail counting: exact hard shadows"),
    ("ssao", "SSAO", "Screen-space ambient occlusion"),
    ("ssao+shadow-map", "SSAO + Shadow Map", "Ambient occlusion combined with shadow maps"),
    ("ssao+shadow-volume", "SSAO + Shadow Volume", "Ambient occlusion combined with shadow volumes"),
)


class SHADOWTK_PG_settings(bpy.types.PropertyGroup):
    technique: bpy.props.EnumProperty(
        name="Technique",
        items=TECHNIQUE_ITEMS,
        default="shadow-map",
        description="How shadows and ambient occlusion are computed",
    )


classes = (SHADOWTK_PG_settings,)


def register_props():
    bpy.types.Scene.shadow_toolkit = bpy.props.PointerProperty(type=SHADOWTK_PG_settings)


def unregister_props():
    del bpy.types.Scene.shadow_toolkit
