"""The shadow-map plan kept from one frame to the next while nothing it is worked out from changes.

Sizing the maps, fitting the slots and finding each light's footprint on screen are numpy over every
caster's support points (:mod:`.slots`): on a 2M-triangle sphere, whose convex hull is nearly every
vertex, 0.6 s of min/max reductions per frame.  They depend only on the casters (each mesh's content
key and placements), the lights, the view, the scene's frame and the settings; :func:`plan_key` is
all of that, and :class:`PlanMemo` keeps the last frame's results under it.  An F12 again on an
unchanged scene (and an animation's static frames, a redraw of the same view) plans nothing; any
change of an input (a moved object, an edited light, another view or setting) plans afresh.

The casters are kept as indices into ``scene.objects`` (a frame's objects are new Python objects
each time the scene is read): the same key means the same objects in the same order.
"""

from __future__ import annotations

import dataclasses

import numpy as np


def _value_key(value):
    """A hashable, exact stand-in for a setting or light field (arrays by shape and bytes)."""
    if isinstance(value, np.ndarray):
        return (value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, (list, tuple)):
        return tuple(_value_key(v) for v in value)
    if isinstance(value, dict):
        return tuple(sorted((str(k), _value_key(v)) for k, v in value.items()))
    return value


def plan_key(scene, settings: dict, view) -> tuple:
    """Everything the plan (map sizes, slots, casters, footprints) is worked out from."""
    objects = tuple((o.mesh.key, o.placements().tobytes(), o.is_floor) for o in scene.objects)
    lights = tuple(
        tuple(_value_key(getattr(light, f.name)) for f in dataclasses.fields(light)) for light in scene.lights
    )
    frame = (np.asarray(scene.center, np.float64).tobytes(), float(scene.radius))
    camera = (view.view_matrix.tobytes(), view.proj_matrix.tobytes(), int(view.width), int(view.height))
    return objects, lights, frame, camera, _value_key(settings)


class PlanMemo:
    """The last frame's plan under its :func:`plan_key`; ``hits`` / ``misses`` count the frames."""

    def __init__(self):
        self.key = None
        self.saved: dict = {}
        self.hits = 0
        self.misses = 0

    def lookup(self, key) -> dict | None:
        """The saved plan of ``key`` (a dict the technique filled), or None (then :meth:`start` a new one)."""
        if self.key is not None and key == self.key:
            self.hits += 1
            return self.saved
        self.misses += 1
        return None

    def start(self, key) -> dict:
        """A new, empty plan for ``key``, to be filled as the frame works it out."""
        self.key, self.saved = key, {}
        return self.saved

    def clear(self) -> None:
        self.key, self.saved = None, {}


def caster_indices(scene, casters: list) -> list:
    """Per light, the indices in ``scene.objects`` of its casters."""
    index = {id(o): i for i, o in enumerate(scene.objects)}
    return [[index[id(o)] for o in objs] for objs in casters]


def casters_of(scene, indices: list) -> list:
    """:func:`caster_indices` back into this frame's objects."""
    objects = scene.objects
    return [[objects[i] for i in idx] for idx in indices]
