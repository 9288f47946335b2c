"""Shadow & AO toolkit: shadow maps, shadow volumes and SSAO through Blender's ``gpu`` module.

``core`` renders without any UI (scene description in numpy -> GPU resources -> passes ->
composite -> image and data passes); ``blender`` is the thin layer of properties,
operators, panels and handlers on top.  ``bpy`` is imported first because the ``gpu``
and ``mathutils`` modules only exist once Blender is loaded.
"""

import bpy  # noqa: F401  (makes ``gpu``/``mathutils`` importable when used as a Python module)
