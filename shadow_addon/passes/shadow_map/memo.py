"""The shadow-map plan kept from one frame to the next while nothing it is worked out from changes.

Sizing the maps, fitting the slots and finding each light's footprint on screen are numpy over every
caster's support points (:mod:`.slots`): on a 2M-triangle sphere, whose convex hull is nearly every
vertex, 0.6 s of min/max reductions per frame.  They depend only on the casters (each mesh's content
key and placements), the lights, the view, the scene's frame and the settings; :func:`plan_key` is
all of that, and :class:`PlanMemo` keeps the last frame's results under it.  An F12 again on an
unchanged scene (and an animation's static frames, a redraw of the same view) plans nothing; any
change of an input (a moved object, an edited light, another view or setting) plans afresh, and
:class:`SlotMemo` keeps what such a plan can take again: each light's slots, which do not depend on the view.

The casters are kept as indices into ``scene.objects`` (a frame's objects are new Python objects
each time the scene is read): the same key means the same objects in the same order.
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np

from .slots import light_slots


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


def _digest(points) -> tuple:
    """Shape and a hash of the values of a point array (kept in a key instead of its bytes: a large scene's casters
    are megabytes)."""
    a = np.ascontiguousarray(points, np.float64)
    return a.shape, hashlib.blake2b(a, digest_size=16).digest()


class SlotMemo:
    """:func:`.slots.light_slots` answers of the last plan, by their inputs' values: a plan made again because the view
    moved (screen-matched sizes, cascades and footprints depend on it) takes each light's slots as they were when
    the light, its casters' points, the scene's box and the size are the same (the demo scene's orbit: the four
    lights' slots were about a third of the Python of a redraw).  Each plan gets copies, so numbering their
    layers leaves the kept ones alone."""

    def __init__(self):
        self._last: dict = {}
        self._now: dict = {}

    def round(self) -> None:
        """A new plan begins: what the last one did not ask for is dropped."""
        self._last, self._now = self._now, {}

    def light_slots(self, light, casters: np.ndarray, receivers: np.ndarray, size: int, margin: int, radius: float):
        key = (
            tuple(_value_key(getattr(light, f.name)) for f in dataclasses.fields(light)),
            _digest(casters),
            _digest(receivers),
            int(size),
            int(margin),
            float(radius),
        )
        hit = self._last.get(key) or self._now.get(key)
        if hit is None:
            hit = light_slots(light, casters, receivers, size, margin, radius)
        self._now[key] = hit
        return hit[0], [None if s is None else dataclasses.replace(s) for s in hit[1]]
