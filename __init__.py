"""Blender extension entry point: register and unregister only.

The repository root is the extension source directory (``blender_manifest.toml``);
everything else lives in :mod:`shadow_addon` (core renderer + Blender layer).
"""

if __package__:  # as Blender's extension package; pytest imports this file alone from a folder like wt-viewport
    from .shadow_addon.blender import register, unregister

__all__ = ["register", "unregister"]
