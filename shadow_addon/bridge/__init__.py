"""Bridges between Blender data and the core's Scene, used by the add-on and by ``reference.peers``.

``sync`` reads Blender (evaluated depsgraph) into a core :class:`~shadow_addon.core.scene.Scene`;
``scene_build`` writes a Scene back as Blender objects.  Both import only ``core`` (and
``bpy``), so the reference package can use them without importing the UI layer.
"""
