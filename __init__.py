"""Blender extension entry point: register and unregister only.

The repository root is the extension source directory (``blender_manifest.toml``);
everything else lives in :mod:`shadow_addon` (core renderer + Blender layer).
"""

from .shadow_addon.blender import register, unregister

__all__ = ["register", "unregister"]
