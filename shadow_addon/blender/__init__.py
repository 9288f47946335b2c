"""The thin Blender layer: properties, operators, panels and handlers.

It only translates Blender state into the core's Scene + View + settings and calls the
core; no rendering logic lives here.  Registration follows Blender's own add-ons
(node_wrangler): one ``classes`` tuple, registered in order and unregistered in reverse,
and nothing in ``register()`` that needs a GPU.
"""

from __future__ import annotations

import bpy

from . import panels, properties

classes = (
    *properties.classes,
    *panels.classes,
)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    properties.register_props()


def unregister():
    properties.unregister_props()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
