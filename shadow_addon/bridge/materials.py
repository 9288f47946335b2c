"""Blender material -> core :class:`~shadow_addon.core.scene.Material`: what the G-buffer reads of it.

A Principled (or Diffuse) BSDF's Base Color when it is a constant, an Image Texture feeding it (sampled with the
active UV map, sRGB-decoded) or a colour attribute, else the material's viewport display colour with one warning
naming the material; emission (Principled's or an Emission shader's) added unlit.  :mod:`.sync` reads the scene's
materials through :func:`material_from_blender`.
"""

from __future__ import annotations

import numpy as np

from ..core.scene import Image, Material


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def image_from_blender(img) -> Image | None:
    """An Image Texture's pixels as linear RGBA (None when the image has no pixels, e.g. a missing file)."""
    w, h = (int(v) for v in img.size)
    if w == 0 or h == 0 or not getattr(img, "has_data", True) and not img.pixels:
        return None
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    px = px.reshape(h, w, 4)
    if not img.is_float and img.colorspace_settings.name == "sRGB":
        px[..., :3] = _srgb_to_linear(px[..., :3])
    return Image(img.name, px)


def _upstream(socket):
    """The node feeding ``socket``, through reroutes (None when nothing is linked)."""
    while socket is not None and socket.is_linked:
        node = socket.links[0].from_node
        if node.type == "REROUTE":
            socket = node.inputs[0]
            continue
        return node
    return None


def _constant_emission(mat, shader, color: str, strength: str) -> tuple[np.ndarray, list[str]]:
    """Linear emitted radiance ``color x strength`` of a shader's two inputs (zero, with a warning, when
    either is driven by a node the toolkit does not read)."""
    c, s = shader.inputs[color], shader.inputs[strength]
    if c.is_linked or s.is_linked:
        return np.zeros(3), [f"material {mat.name!r}: its emission is driven by nodes the toolkit does not read"]
    return np.array(c.default_value[:3], dtype=np.float64) * float(s.default_value), []


def material_from_blender(mat, images: dict | None = None) -> tuple[Material, list[str]]:
    """``(Material, warnings)``: what the G-buffer reads for ``mat`` (see the module docstring)."""
    fallback = np.array(mat.diffuse_color[:3], dtype=np.float64)
    nt = mat.node_tree
    if nt is None:
        return Material(mat.name, fallback), []
    out = next((n for n in nt.nodes if n.type == "OUTPUT_MATERIAL" and n.is_active_output), None)
    out = out or next((n for n in nt.nodes if n.type == "OUTPUT_MATERIAL"), None)
    shader = _upstream(out.inputs["Surface"]) if out is not None else None
    if shader is None:
        return Material(mat.name, fallback), []
    if shader.type == "EMISSION":  # an emitter and nothing else: black to light, its radiance to the camera
        emission, warnings = _constant_emission(mat, shader, "Color", "Strength")
        return Material(mat.name, np.zeros(3), emission=emission), warnings
    sockets = {"BSDF_PRINCIPLED": "Base Color", "BSDF_DIFFUSE": "Color"}
    if shader.type not in sockets:
        return Material(mat.name, fallback), [
            f"material {mat.name!r}: its surface is a {shader.bl_label} shader; using its viewport display colour"
        ]
    emission, warnings = np.zeros(3), []
    if shader.type == "BSDF_PRINCIPLED" and "Emission Strength" in shader.inputs:
        emission, warnings = _constant_emission(mat, shader, "Emission Color", "Emission Strength")
    base, base_warnings = _base_color(mat, shader.inputs[sockets[shader.type]], sockets[shader.type], fallback, images)
    base.emission = emission
    if shader.type == "BSDF_PRINCIPLED" and "Alpha" in shader.inputs:
        warnings += _read_alpha(mat, base, shader.inputs["Alpha"], images)
    return base, warnings + base_warnings


def _blend_method(mat) -> str:
    """``blended`` when the material asks to be blended over what is behind it, else ``dithered``
    (Blender 4.2+ ``surface_render_method``; older releases' ``blend_method``)."""
    method = getattr(mat, "surface_render_method", None)
    if method is not None:
        return "blended" if method == "BLENDED" else "dithered"
    return "blended" if getattr(mat, "blend_method", "OPAQUE") == "BLEND" else "dithered"


def _read_alpha(mat, material: Material, socket, images) -> list[str]:
    """Fill ``material``'s opacity from a Principled BSDF's Alpha: a constant, or an Image Texture's
    alpha; and how it shows (``scene.BLENDS``): an alpha image cuts the surface (``clip``) unless the
    material is Blended, a constant opacity below 1 blends (as Cycles shows it whatever the method)."""
    source = _upstream(socket)
    if source is None:
        material.alpha = float(socket.default_value)
        if material.alpha < 1.0:
            material.blend = "blend"
        return []
    if source.type == "TEX_IMAGE" and source.image is not None:
        image = _image(source, images)
        if image is not None:
            material.alpha_image = image
            material.blend = "blend" if _blend_method(mat) == "blended" else "clip"
            return []
    return [f"material {mat.name!r}: its Alpha comes from a {source.bl_label} node the toolkit does not read: opaque"]


def _image(node, images) -> Image | None:
    """The pixels of an Image Texture node's image (shared through ``images``), None without pixels."""
    img = node.image
    key = (img.name, tuple(img.size), bool(img.is_dirty))
    cached = images.get(key) if images is not None else None
    image = cached if cached is not None else image_from_blender(img)
    if image is None:
        return None
    if images is not None:
        images[key] = image
    image.interpolation = "Closest" if node.interpolation == "Closest" else "Linear"
    return image


def _base_color(mat, socket, label: str, fallback, images) -> tuple[Material, list[str]]:
    """The albedo part of a material: the socket's constant colour, an Image Texture, or a colour attribute."""
    source = _upstream(socket)
    if source is None:
        return Material(mat.name, np.array(socket.default_value[:3], dtype=np.float64)), []
    if source.type in ("VERTEX_COLOR", "ATTRIBUTE"):  # Color Attribute / Attribute node: the mesh's colours
        return Material(mat.name, fallback, vertex_colors=True), []
    if source.type == "TEX_IMAGE" and source.image is not None:
        image = _image(source, images)
        if image is None:
            return Material(mat.name, fallback), [
                f"material {mat.name!r}: image {source.image.name!r} has no pixels (missing file?); "
                "using its viewport colour"
            ]
        return Material(mat.name, fallback, image=image), []
    return Material(mat.name, fallback), [
        f"material {mat.name!r}: its {label} comes from a {source.bl_label} node the toolkit "
        "does not read; using its viewport display colour"
    ]
