"""How many triangles fit: the triangle limit from memory, not a constant.

A scene is refused only when its meshes cannot fit in what the GPU can give them: the estimate is
:data:`BYTES_PER_TRIANGLE` (every pass's vertex data of one triangle, with margin) times the
triangles of every distinct mesh (counted once however many instances draw it: they are drawn
instanced from one copy), against :func:`gpu_memory_budget`.  Python's ``gpu`` module has no
query for free video memory, so the budget is

- ``SHADOW_TOOLKIT_GPU_MEMORY_MB`` when set (a studio's own figure);
- on a software renderer (Mesa llvmpipe, softpipe, SwiftShader: "GPU" memory is the machine's),
  half of the memory available now (``/proc/meminfo``'s MemAvailable);
- else :data:`DEFAULT_GPU_BUDGET` (4 GiB: what a desktop GPU with 8 GiB usually has left beside
  Blender's own buffers).

The add-on's Triangle Limit (0: automatic, this estimate) overrides it with a fixed count.
"""

from __future__ import annotations

import os

BYTES_PER_TRIANGLE = 512
"""GPU bytes one triangle costs across the passes: the G-buffer's corners (position, normal, UV and
colour: 132 bytes), a shadow-map caster's positions and indices (about 20), the shadow volumes'
edges and faces (about 150), doubled for the buffers Blender stages them through and rounded."""
DEFAULT_GPU_BUDGET = 4 << 30
"""Bytes assumed free for mesh data on a hardware GPU (see the module docstring)."""
SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swiftshader", "software")


def _available_ram() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def gpu_memory_budget(renderer_name: str | None = None) -> tuple[int, str]:
    """``(bytes, where the figure comes from)`` for mesh data on the GPU (see the module docstring)."""
    env = os.environ.get("SHADOW_TOOLKIT_GPU_MEMORY_MB", "").strip()
    if env:
        try:
            return int(float(env) * (1 << 20)), "SHADOW_TOOLKIT_GPU_MEMORY_MB"
        except ValueError:
            pass
    if renderer_name is None:
        try:
            import bpy  # noqa: F401
            import gpu

            renderer_name = gpu.platform.renderer_get()
        except Exception:  # noqa: BLE001 - no GPU module (a plain Python): assume hardware
            renderer_name = ""
    if any(s in renderer_name.lower() for s in SOFTWARE_RENDERERS):
        ram = _available_ram()
        if ram:
            return ram // 2, f"half the free memory of a software renderer ({renderer_name})"
    return DEFAULT_GPU_BUDGET, "the default budget of a hardware GPU"


def triangle_limit(renderer_name: str | None = None) -> tuple[int, str]:
    """``(most triangles, why)``: the budget over :data:`BYTES_PER_TRIANGLE`."""
    budget, source = gpu_memory_budget(renderer_name)
    return budget // BYTES_PER_TRIANGLE, source


def too_large(triangles: int, instances: int, renderer_name: str | None = None) -> str | None:
    """The one-line refusal of a scene of ``triangles`` (its distinct meshes', drawn by ``instances`` mesh
    instances), or None when it fits."""
    limit, source = triangle_limit(renderer_name)
    if triangles <= limit:
        return None
    need = triangles * BYTES_PER_TRIANGLE
    budget = limit * BYTES_PER_TRIANGLE
    return (
        f"{triangles:,} triangles ({instances:,} mesh instances) need about {need / (1 << 30):.1f} GiB of GPU "
        f"memory, more than the {budget / (1 << 30):.1f} GiB available ({source})"
    )
