"""Shadow & AO toolkit: shadow maps, shadow volumes and SSAO through Blender's ``gpu`` module.

``core`` renders without any UI (scene description in numpy -> GPU resources -> passes ->
composite -> image and data passes); ``blender`` is the thin layer of properties,
operators, panels and handlers on top.

The package itself imports nothing of Blender: the plain-numpy parts (settings, shader
interfaces, the shadow techniques' planning) import and test without ``bpy``.  A module that
needs ``gpu``, ``mathutils`` or ``bmesh`` imports ``bpy`` just before them, because those modules
only exist once Blender is loaded.
"""
