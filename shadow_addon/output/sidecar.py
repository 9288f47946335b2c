"""The JSON sidecar written beside every render: built, checked and read back here, for every entry point.

A sidecar holds everything needed to render the same picture elsewhere (``render.py --scene``): the camera's
matrices, the lights, each object's source and raw-to-world matrix, the technique and its settings, the frame's
figures.  An OBJ source also records the file's size in bytes, its SHA-256 and the reader's version
(:data:`~shadow_addon.core.mesh.READER_VERSION`), so :func:`read` can tell a mesh that changed since.  The
command line (:mod:`shadow_addon.cli`) and the sweep's render processes write through :func:`build`; bad
input is an :class:`~shadow_addon.core.errors.InputError` of one line naming the file.
"""

from __future__ import annotations

import json
import os

import numpy as np

from ..core.errors import InputError
from ..core.mesh import READER_VERSION, MeshError, floor_mesh, load_obj
from ..core.scene import LIGHT_TYPES, CameraSpec, Light, Scene, SceneObject

FORMAT = "shadow-toolkit-render/1"
TOOL_VERSION = "0.1.0"
"""The toolkit's version, as sidecars and ``render.py --version`` give it."""
MESH_IDENTITY = ("bytes", "sha256", "reader")
"""What an OBJ source records of the file it read (see :func:`~shadow_addon.core.mesh.load_obj`)."""


# -- writing -------------------------------------------------------------------------------------


def build(scene: Scene, view, frame, stem: str, image: str, npz: str | None, renderer_string: str) -> dict:
    """The sidecar of one render: what :func:`read` needs to render it again, and the frame's figures."""
    import bpy

    def degrees_fov(proj):
        return float(np.degrees(2.0 * np.arctan(1.0 / proj[1, 1]))) if abs(proj[3, 3]) < 0.5 else None

    data = {
        "format": FORMAT,
        "tool_version": TOOL_VERSION,
        "blender_version": bpy.app.version_string,
        "gpu_renderer": renderer_string,
        "stem": stem,
        "image": image,
        "passes": npz,
        "width": view.width,
        "height": view.height,
        "camera": {
            "world_to_view": view.view_matrix.tolist(),
            "view_to_clip": view.proj_matrix.tolist(),
            "position": view.position.tolist(),
            "fov_y_degrees": degrees_fov(view.proj_matrix),
        },
        "technique": frame.technique,
        "settings": frame.settings,
        "timings_ms": {k: round(v, 3) for k, v in frame.timings.items()},
        "info": frame.info,
        "warnings": frame.warnings,
    }
    data.update(scene.to_dict())
    return data


# -- checking --------------------------------------------------------------------------------------


def _numbers_field(value, shape: tuple, name: str) -> None:
    """A sidecar field that must be finite numbers of ``shape``; InputError text without the path."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"field {name} must be numbers") from None
    if arr.shape != shape:
        want = "x".join(str(n) for n in shape) if len(shape) > 1 else f"{shape[0]} numbers"
        raise InputError(f"field {name} must be {want}, got shape {arr.shape or 'a single value'}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"field {name} has NaN or infinite numbers")


def _optional_number(d: dict, key: str, name: str, allow_null: bool = False) -> None:
    if key not in d or (allow_null and d[key] is None):
        return
    value = d[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
        raise InputError(f"field {name} must be a finite number >= 0")


def check(data) -> None:
    """The fields :func:`read` reads, with a plain message for the first bad one."""

    def need(d, key, kind, name):
        if not isinstance(d, dict) or key not in d:
            raise InputError(f"missing field {name}")
        if not isinstance(d[key], kind):
            raise InputError(f"field {name} has the wrong type")
        return d[key]

    if not isinstance(data, dict):
        raise InputError("a sidecar is a JSON object, this file holds something else")
    for i, o in enumerate(need(data, "objects", list, "objects")):
        src = need(o, "source", dict, f"objects[{i}].source")
        kind = need(src, "type", str, f"objects[{i}].source.type")
        if kind == "floor":
            size = need(src, "size", (int, float), f"objects[{i}].source.size")
            if not (np.isfinite(size) and size > 0):
                raise InputError(f"field objects[{i}].source.size must be a positive number")
        elif kind == "obj":
            need(src, "path", str, f"objects[{i}].source.path")
        elif kind != "blender":
            raise InputError(f"field objects[{i}].source.type must be floor, obj or blender, got {kind!r}")
        _numbers_field(need(o, "matrix", list, f"objects[{i}].matrix"), (4, 4), f"objects[{i}].matrix")
        _numbers_field(need(o, "color", list, f"objects[{i}].color"), (3,), f"objects[{i}].color")
        _optional_number(o, "checker", f"objects[{i}].checker")
    cam = need(data, "camera", dict, "camera")
    for key in ("world_to_view", "view_to_clip"):
        _numbers_field(need(cam, key, list, f"camera.{key}"), (4, 4), f"camera.{key}")
    for i, light in enumerate(need(data, "lights", list, "lights")):
        type_ = need(light, "type", str, f"lights[{i}].type")
        if type_ not in LIGHT_TYPES:
            raise InputError(f"field lights[{i}].type must be one of {', '.join(LIGHT_TYPES)}, got {type_!r}")
        for key in ("position", "direction"):
            _numbers_field(need(light, key, list, f"lights[{i}].{key}"), (3,), f"lights[{i}].{key}")
        if "color" in light:
            _numbers_field(light["color"], (3,), f"lights[{i}].color")
        for key in ("energy", "spot_angle", "spot_blend", "radius"):
            _optional_number(light, key, f"lights[{i}].{key}", allow_null=key.startswith("spot"))
    for key in ("ambient", "background"):
        _numbers_field(need(data, key, list, key), (3,), key)
    frame = need(data, "frame", dict, "frame")
    _numbers_field(need(frame, "center", list, "frame.center"), (3,), "frame.center")
    radius = need(frame, "radius", (int, float), "frame.radius")
    if not (np.isfinite(radius) and radius > 0):
        raise InputError("field frame.radius must be a positive number")
    stem = data.get("stem", "scene")
    if not isinstance(stem, str) or not stem or os.sep in stem or (os.altsep and os.altsep in stem):
        raise InputError("field stem must be a file name (no folders)")
    if not isinstance(data.get("technique", "none"), str):
        raise InputError("field technique must be a technique name such as ssao+shadow-map")
    if not isinstance(data.get("settings", {}), dict):
        raise InputError("field settings must be an object of technique settings")
    for key in ("width", "height"):
        value = need(data, key, int, key)
        if not 1 <= value <= 1 << 20:
            raise InputError(f"field {key} must be a positive whole number, got {value}")


# -- reading --------------------------------------------------------------------------------------


def read(path: str, blender_mesh=None, allow_changed_mesh: bool = False) -> tuple[Scene, dict]:
    """Rebuild the scene, view size and technique of a sidecar written by :func:`build`.

    ``blender_mesh(source, path)`` gives the mesh of a ``blender`` object (the command line passes one that
    reads the open file; without it such a sidecar is refused).  An OBJ whose size or content hash differs
    from what the sidecar recorded is refused in one line, or with ``allow_changed_mesh`` rendered as it is
    now with a warning; the warnings are in ``data["read_warnings"]``.
    """

    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: line {exc.lineno}: not a readable JSON sidecar ({exc.msg.lower()})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a readable JSON sidecar (not UTF-8 text)") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, not a JSON sidecar") from None
    except OSError as exc:
        raise InputError(f"{path}: not a readable JSON sidecar ({exc.strerror or 'cannot read'})") from None
    except (ValueError, RecursionError):
        raise InputError(f"{path}: not a readable JSON sidecar") from None
    try:
        check(data)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    try:
        objects = []
        data["read_warnings"] = []
        for o in data["objects"]:
            src = o["source"]
            if src["type"] == "floor":
                mesh = floor_mesh(src["size"])
            elif src["type"] == "obj":
                mesh, _ = load_obj(src["path"], keep_axes=src.get("keep_axes", False))
                now = {k: mesh.source[k] for k in MESH_IDENTITY if k in mesh.source}
                data["read_warnings"] += _mesh_changes(path, src, now, allow_changed_mesh)
                mesh.source.update(src)
                mesh.source.update(now)  # what was read, so a new sidecar records the mesh it rendered
            elif blender_mesh is None:
                raise InputError(f"{path}: object {src.get('object')!r} is a Blender object: open its file")
            else:
                mesh = blender_mesh(src, path)
            objects.append(SceneObject(mesh, o["matrix"], color=o["color"], checker=o.get("checker", 0.0)))
        cam = data["camera"]
        camera = CameraSpec(view_matrix=np.array(cam["world_to_view"]), proj_matrix=np.array(cam["view_to_clip"]))
        scene = Scene(
            objects=objects,
            lights=[Light.from_dict(d) for d in data["lights"]],
            camera=camera,
            ambient=np.array(data["ambient"]),
            background=np.array(data["background"]),
            center=np.array(data["frame"]["center"]),
            radius=float(data["frame"]["radius"]),
        )
        data["size"] = (int(data["width"]), int(data["height"]))
    except InputError:  # already one line naming the sidecar (a changed mesh, a Blender object)
        raise
    except MeshError as exc:  # an OBJ the sidecar names: both files in the line
        raise InputError(f"{path}: {exc}") from None
    except KeyError as exc:
        raise InputError(f"{path}: sidecar is missing field {exc.args[0]!r}") from None
    except (TypeError, ValueError, IndexError):
        raise InputError(f"{path}: sidecar has a field of the wrong type or shape") from None
    return scene, data


def _mesh_changes(path: str, recorded: dict, now: dict, allow: bool) -> list[str]:
    """Warnings for an OBJ that is not what the sidecar rendered (an InputError unless ``allow``)."""
    obj = recorded["path"]
    warnings = []
    if "sha256" in recorded and (recorded.get("bytes"), recorded["sha256"]) != (now.get("bytes"), now.get("sha256")):
        sizes = f"{recorded.get('bytes')} bytes then, {now.get('bytes')} now"
        if not allow:
            raise InputError(
                f"{path}: {obj} changed since this sidecar was written ({sizes}); "
                "--allow-changed-mesh renders it as it is now"
            )
        warnings.append(f"{obj} changed since {os.path.basename(path)} was written ({sizes}): rendered as it is now")
    if "reader" in recorded and recorded["reader"] != READER_VERSION:
        warnings.append(
            f"{obj} was read by OBJ reader version {recorded['reader']}, this one is {READER_VERSION}: "
            "the mesh may differ slightly"
        )
    return warnings
