"""Blender extension entry point: register and unregister only.

The repository root is the extension source directory (``blender_manifest.toml``);
everything else lives in :mod:`shadow_addon` (core renderer + Blender layer).
"""

if __package__:  # Blender imports the extension as a package (bl_ext.<repo>.shadow_toolkit)
    from .shadow_addon.blender import register, unregister

    __all__ = ["register", "unregister"]
# else: imported as a lone module, as pytest does with a checkout whose folder name is no Python identifier
