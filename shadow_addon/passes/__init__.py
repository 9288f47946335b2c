"""Render passes: the G-buffer, the full-screen helper, the techniques and the composite.

Each technique is one module here (``shadow_map``, ``shadow_volume``, ``ssao``) with its
shaders in ``gpu_shaders/<module>/``; it subclasses :class:`.technique.Technique`.  The
list of techniques a frame can run is :mod:`shadow_addon.render.registry`, one layer up:
this package never imports the renderer.
"""
