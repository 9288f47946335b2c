"""The thin Blender layer: properties, operators, panels, the viewport overlay and a render engine.

It only translates Blender state into the core's Scene + View + settings and calls the
core; no rendering logic lives here.  Registration follows Blender's own add-ons
(node_wrangler): one ordered tuple of classes, registered in order and unregistered in
reverse, and nothing in ``register()`` that needs a GPU (the overlay's renderer is made
on its first draw; :mod:`.lifetime` frees every GPU object at exit, file load and
disable).  The property groups and technique sub-panels are generated from the
technique registry, so the tuple is built when the add-on registers.
"""

from __future__ import annotations

import bpy

from ..core import compat
from . import engine, lifetime, operators, overlay, panels, properties

_registered: list[type] = []
"""The classes registered by :func:`register`, in order (unregistered in reverse)."""


def build_classes() -> tuple[type, ...]:
    props = properties.build_classes()
    return (*props, *operators.classes, *panels.build_classes(), *engine.classes)


def register():
    problem = compat.version_problem()  # older than the oldest tested Blender: say so, register nothing
    if problem:
        raise RuntimeError(problem)
    for cls in build_classes():
        bpy.utils.register_class(cls)
        _registered.append(cls)
    properties.register_props()
    operators.register_menus()
    engine.register()
    overlay.register()
    lifetime.register()


def unregister():
    lifetime.unregister()  # frees every GPU object the add-on holds
    overlay.unregister()
    engine.unregister()
    operators.unregister_menus()
    properties.unregister_props()
    for cls in reversed(_registered):
        bpy.utils.unregister_class(cls)
    _registered.clear()
