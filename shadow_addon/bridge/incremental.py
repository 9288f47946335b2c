"""F12 after F12 on a kept render depsgraph (Persistent Data): the last frame's core scene again, with only the
objects Blender says moved placed anew.

With Persistent Data Blender keeps the engine and its render depsgraph between renders, and ``depsgraph.updates``
then lists exactly what changed since the last render (nothing at all for an unchanged scene; ``Object`` with
``is_updated_transform`` alone for a moved object).  :func:`~shadow_addon.bridge.sync.scene_from_blender` walks
every object instance each time (2,000 objects: a fifth of a warm shadow-map F12 in Python); :class:`KeptScene`
skips that walk when the updates are only moves of mesh objects the last scene holds once, from no instancer,
and patches their matrices.  Anything else (a geometry, material, light, camera, world or scene edit, an
instancer moved, a frame, size or view layer of its own) reads the scene afresh, as does the frame after a
failed one: the engine drops the kept scene when a frame fails, and a scene is kept only once it was read whole.
"""

from __future__ import annotations

import dataclasses
from collections import Counter

import bpy
import numpy as np

from . import sync


def moved_objects(updates) -> dict | None:
    """``{original name: evaluated object}`` of the mesh objects whose placement alone changed, or None when an
    update is of anything else (an empty dict: nothing changed)."""
    out = {}
    for update in updates:
        ident = update.id
        if not isinstance(ident, bpy.types.Object) or ident.type != "MESH" or ident.is_instancer:
            return None
        if update.is_updated_geometry or update.is_updated_shading or not update.is_updated_transform:
            return None
        out[ident.original.name] = ident
    return out


def world_boxes(objects) -> np.ndarray:
    """(N, 2, 3): each object's exact world box (``SceneObject.world_box``): ``[k, 0]`` lo, ``[k, 1]`` hi; +inf /
    -inf where it has no vertices."""
    out = np.empty((len(objects), 2, 3))
    out[:, 0], out[:, 1] = np.inf, -np.inf
    for k, o in enumerate(objects):
        box = o.world_box(True)
        if box is not None:
            out[k, 0], out[k, 1] = box
    return out


def frame_from_boxes(scene, boxes: np.ndarray) -> None:
    """:func:`~shadow_addon.bridge.sync.frame_scene` from kept per-object boxes (:func:`world_boxes`): the same
    centre and radius (a min and max of the same boxes), without asking every object for its box again (2,000
    objects: about 12 ms a moved F12)."""
    if not scene.objects:
        return
    floor = np.array([o.is_floor for o in scene.objects])
    use = boxes[floor.all() | ~floor]
    use = use[np.isfinite(use[:, 0, 0])]
    if len(use):
        sync.set_frame(scene, use[:, 0].min(axis=0), use[:, 1].max(axis=0))
    else:  # (as Scene.world_bounds gives it: the frame as it is)
        sync.set_frame(scene, scene.center - scene.radius, scene.center + scene.radius)


class KeptScene:
    """The last core scene read for one scene / view layer, under the key of what it was read for
    (``stats``: ``scenes_kept`` / ``scenes_patched`` / ``scenes_read``)."""

    def __init__(self):
        self.scene = None
        self.key = None
        self.single: dict[str, int] = {}  # original name -> index in scene.objects, where it is there once
        self.boxes = None  # (N, 2, 3) each object's world box (world_boxes), made at the first move
        self.stats: Counter = Counter()

    def clear(self) -> None:
        self.scene, self.key, self.single, self.boxes = None, None, {}, None

    def take(self, key, updates):
        """The scene for ``key`` after ``updates`` (``depsgraph.updates``), or None: read it afresh (and
        :meth:`keep` it); the scene taken stays kept for the next F12 (a failed frame clears it)."""
        scene, kept_key, single, boxes = self.scene, self.key, self.single, self.boxes
        self.clear()
        if scene is None or kept_key != key:
            return None
        moved = moved_objects(updates)
        if moved is None or any(name not in single for name in moved):
            return None
        if moved:
            objects = list(scene.objects)
            boxes = world_boxes(objects) if boxes is None else boxes.copy()
            for name, ev in moved.items():
                k = single[name]
                objects[k] = dataclasses.replace(objects[k], matrix=sync.matrix_np(ev.matrix_world))
                boxes[k] = world_boxes(objects[k : k + 1])[0]
            scene = dataclasses.replace(scene, objects=objects, warnings=list(scene.warnings))
            frame_from_boxes(scene, boxes)
        self.stats["scenes_patched" if moved else "scenes_kept"] += 1
        # kept again at once (its objects are where they were, so ``single`` holds): the next unchanged F12 takes
        # it too.  The frame gets copies of the lists, so what a frame adds to them is not kept
        self.scene, self.key, self.single, self.boxes = scene, key, single, boxes
        return dataclasses.replace(scene, objects=list(scene.objects), warnings=list(scene.warnings))

    def keep(self, key, scene, origins: list) -> None:
        """Keep ``scene`` (read for ``key``); ``origins``: per object of it ``(original name, from an instancer)``,
        as :func:`~shadow_addon.bridge.sync.scene_from_blender` records them."""
        counts: dict[str, int] = {}
        for name, _ in origins:
            counts[name] = counts.get(name, 0) + 1
        self.scene, self.key = scene, key
        self.single = {name: k for k, (name, inst) in enumerate(origins) if counts[name] == 1 and not inst}
        self.stats["scenes_read"] += 1
