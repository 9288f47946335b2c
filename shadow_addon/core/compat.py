"""Where Blender 4.2 LTS, 4.5 LTS and 5.0 differ, both forms in one place.

The toolkit runs on every release of the version matrix (``make test``: 5.0.1, 4.5.17,
4.2.23) from one code base.  Each difference is chosen by *feature*, probed once and
lazily (nothing here touches the GPU at import time), never by comparing version
numbers; :func:`blender_version` exists only to tell a user that their Blender is older
than the oldest tested release.  This module imports nothing from the rest of the
package.

Differences handled here:

- **Attaching one layer of a texture array to a framebuffer.**  5.0 reads the
  ``{"texture": tex, "layer": i}`` dict of ``GPUFrameBuffer(depth_slot=..., color_slots=...)``
  as documented.  4.2 and 4.5 match the dict's keys inverted (a key is taken as
  ``texture`` when it is *not* ``"texture"``, as ``layer`` when it is not ``"layer"``), so the
  documented dict raises ``TypeError: 'GPUTexture' object cannot be interpreted as an integer``
  while ``{"layer": tex, "texture": i}`` attaches layer ``i``: the same GPU call, the same
  array, the same shaders.  :func:`layer_attachment` probes which spelling the running
  Blender reads correctly (clearing two layers of a tiny array and reading them back) and
  builds that one.
- **``GPUShaderCreateInfo.depth_write``** exists in 4.5 and 5.0, not in 4.2: :func:`depth_write`.
- **EEVEE's engine id** is ``BLENDER_EEVEE_NEXT`` in 4.2 and 4.5: :func:`engine_id`.

Checked and found equal on all three (no entry needed): the reversed strides of
``numpy.asarray(gpu.types.Buffer)`` (see ``core/gpu_util.buffer_to_numpy``), ``GPUTexture.read()``
of an array returning layer 0 only.  The decision and measurements are in ``docs/compat.md``.
"""

from __future__ import annotations

import functools

MIN_VERSION = (4, 2, 23)
"""The oldest Blender the version matrix tests (keep equal to ``blender_version_min``)."""

TESTED_VERSIONS = ((4, 2, 23), (4, 5, 17), (5, 0, 1))
"""The releases ``make test`` runs: the whole suite on the last, the ``lts`` subset on the others."""


def blender_version() -> tuple[int, int, int]:
    """The running Blender's version (the only place in the toolkit that asks)."""
    import bpy

    return tuple(bpy.app.version)


def version_problem(version: tuple[int, int, int] | None = None) -> str | None:
    """A one-line reason why this Blender cannot run the toolkit, or ``None`` when it can."""
    version = tuple(version or blender_version())
    if version < MIN_VERSION:
        have = ".".join(map(str, version))
        need = ".".join(map(str, MIN_VERSION))
        return (
            f"Shadow & AO Toolkit needs Blender {need} or newer (tested: "
            + ", ".join(".".join(map(str, v)) for v in TESTED_VERSIONS)
            + f"); this is Blender {have}"
        )
    return None


# -- framebuffer attachments ------------------------------------------------------------------------


def _documented(tex, layer: int) -> dict:
    return {"texture": tex, "layer": layer}


def _inverted_keys(tex, layer: int) -> dict:
    # Blender 4.2/4.5 take the first key that is not "texture" as the texture and the next key
    # that is not "layer" as the layer: this dict is read as texture=tex, layer=layer there.
    return {"layer": tex, "texture": layer}


def _reads_layer(make) -> bool:
    """Whether ``make(tex, i)`` attaches layer ``i``: clear layers 0 and 1, read both back."""
    import bpy  # noqa: F401
    import gpu

    tex = gpu.types.GPUTexture((1, 1), layers=2, format="R32F")
    try:
        fbs = [gpu.types.GPUFrameBuffer(color_slots=(make(tex, i),)) for i in range(2)]
    except (TypeError, ValueError):
        return False
    for i, fb in enumerate(fbs):
        with fb.bind():
            fb.clear(color=(float(i + 1), 0.0, 0.0, 1.0))
    seen = []
    for fb in fbs:
        with fb.bind():
            seen.append(str(fb.read_color(0, 0, 1, 1, 1, 0, "FLOAT").to_list()))  # [[[v]]]
    return seen == ["[[[1.0]]]", "[[[2.0]]]"]


@functools.cache
def _layer_form():
    for make in (_documented, _inverted_keys):
        if _reads_layer(make):
            return make
    raise RuntimeError("this Blender cannot attach one layer of a texture array to a framebuffer")


def layer_attachment(tex, layer: int) -> dict:
    """The ``GPUFrameBuffer`` slot argument that attaches layer ``layer`` of the array ``tex``.

    Needs a GPU context (the first call probes the running Blender once).
    """
    return _layer_form()(tex, layer)


# -- shader create info -----------------------------------------------------------------------------


def depth_write(info, mode: str = "ANY") -> None:
    """Declare how a fragment shader writes ``gl_FragDepth`` (a hint to the driver).

    4.5 and 5.0 have ``GPUShaderCreateInfo.depth_write``; 4.2 has no such call and compiles a
    shader that writes ``gl_FragDepth`` without it.
    """
    declare = getattr(info, "depth_write", None)
    if declare is not None:
        declare(mode)


# -- render engines -----------------------------------------------------------------------------------


@functools.cache
def engine_id(name: str) -> str:
    """The running Blender's identifier of a built-in render engine named as in 5.0.

    EEVEE is ``BLENDER_EEVEE`` in 5.0 and ``BLENDER_EEVEE_NEXT`` in 4.2 and 4.5.
    """
    import bpy

    known = bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items.keys()
    if name == "BLENDER_EEVEE" and name not in known and "BLENDER_EEVEE_NEXT" in known:
        return "BLENDER_EEVEE_NEXT"
    return name
