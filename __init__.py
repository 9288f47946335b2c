"""Blender extension entry point: register and unregister only.

The repository root is the extension source directory (``blender_manifest.toml``);
everything else lives in :mod:`shadow_addon` (core renderer + Blender layer).
"""

if (__package__ or "").startswith("bl_ext."):  # Blender imports the extension as bl_ext.<repo>.shadow_toolkit
    from .shadow_addon.blender import register, unregister

    __all__ = ["register", "unregister"]
# else: imported by pytest as the checkout's package (its folder name, e.g. "main") or as a lone module: nothing
# of Blender is loaded, so the pure-numpy tier (tests/unit) runs without bpy whatever the folder is called
