"""The renderer (scene + view + settings -> frame) and the technique registry.

It sits above :mod:`shadow_addon.passes` (what it orchestrates) and below every user of
the toolkit: ``cli``, ``reference`` and the ``blender`` layer.
"""
