"""A camera inside a closed mesh (plain numpy): which lights can light nothing the camera sees.

Seen from inside a closed mesh, every visible point is on the mesh's inner side or on something
inside it, so a light outside the mesh lights none of them: the segment to the light crosses the
closed surface.  A shadow map gets that right only up to its bias: where the inner faces meet at
the light's silhouette, the normal offset moves the lookup point past the occluder and specks of
light leak (issue 26: 0.095 % of pixels; shadow volumes are exact).  :func:`enclosing` finds the
closed caster around the camera, :func:`outside_lights` the lights whose visibility is then 0
everywhere, which the technique writes instead of looking the maps up.

"Every visible point is inside" needs more than the eye inside: the near plane must not cut the
surface (the camera would see past it).  So the test is that the ball around the eye through the
near plane's corners holds no point of the surface (:func:`point_triangle_distance`) and the eye's
winding number is 1.
"""

from __future__ import annotations

import numpy as np

WINDING_TOLERANCE = 0.1
"""How far from 1 (inside) or 0 (outside) a winding number may be (a closed, consistently wound mesh
gives integers up to rounding; anything else is not decided)."""


def winding_number(point: np.ndarray, corners: np.ndarray) -> float:
    """The generalised winding number of ``point`` w.r.t. the triangles ``corners`` ``(T, 3, 3)``: the
    sum of their signed solid angles over 4 pi (van Oosterom and Strackee), 1 inside a closed outward
    surface, 0 outside."""
    a, b, c = (corners[:, i] - point for i in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = (
        la * lb * lc
        + np.einsum("ij,ij->i", a, b) * lc
        + np.einsum("ij,ij->i", b, c) * la
        + np.einsum("ij,ij->i", c, a) * lb
    )
    return float(np.sum(2.0 * np.arctan2(det, den)) / (4.0 * np.pi))


def _segment_distance(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Distance from the origin to each segment ``u[i]..v[i]``."""
    d = v - u
    dd = np.einsum("ij,ij->i", d, d)
    t = np.clip(-np.einsum("ij,ij->i", u, d) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)
    return np.linalg.norm(u + t[:, None] * d, axis=1)


def point_triangle_distance(point: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Distance from ``point`` to each triangle of ``corners`` ``(T, 3, 3)`` (degenerate ones: their edges)."""
    a, b, c = (corners[:, i] - point for i in range(3))
    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)
    along = np.einsum("ij,ij->i", a, n) / np.where(nn > 0.0, nn, 1.0)
    x = n * along[:, None]  # the point's projection onto each plane
    inside = nn > 0.0
    for p, q in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(q - p, x - p), n) >= 0.0
    edges = np.minimum(np.minimum(_segment_distance(a, b), _segment_distance(b, c)), _segment_distance(c, a))
    return np.where(inside, np.abs(along) * np.sqrt(nn), edges)


def near_reach(view) -> tuple[np.ndarray, float]:
    """``(eye, radius)``: the camera's position and the distance from it to the farthest near-plane corner."""
    inv_view = view.inverse_view
    ndc = np.array([[x, y, -1.0, 1.0] for x in (-1.0, 1.0) for y in (-1.0, 1.0)])
    corners = ndc @ view.inverse_proj.T
    corners = corners[:, :3] / corners[:, 3:4]
    return inv_view[:3, 3].copy(), float(np.max(np.linalg.norm(corners, axis=1)))


def enclosing(scene, view) -> tuple[object | None, object | None]:
    """``(enclosure, suspect)``: the closed caster whose inside holds everything the camera sees (None
    if none), and a closed caster around the eye whose surface the near plane may cut (None if none:
    then what the camera sees is not decided here)."""
    from ...core.instances import placed_around

    eye, reach = near_reach(view)
    suspect = None
    objs = [p for o in scene.objects if not o.is_floor and o.mesh.report.closed for p in placed_around(o, eye)]
    for obj in objs:
        box = obj.world_box()  # kept on the mesh per placement: no vertex touched on a warm frame
        if box is None or not (np.all(eye > box[0]) and np.all(eye < box[1])):
            continue  # the eye is outside the object's box
        corners = obj.world_positions()[np.asarray(obj.mesh.triangles)]
        if abs(abs(winding_number(eye, corners)) - 1.0) > WINDING_TOLERANCE:
            continue
        if float(point_triangle_distance(eye, corners).min()) > reach:
            return obj, None
        suspect = obj
    return None, suspect


def outside_lights(lights, enclosure) -> list[int]:
    """Indices of the shadow-casting lights outside the closed ``enclosure`` (a sun always is)."""
    if enclosure is None:
        return []
    corners = enclosure.world_positions()[np.asarray(enclosure.mesh.triangles)]
    out = []
    for i, light in enumerate(lights):
        if not light.cast_shadow:
            continue
        if (
            light.type == "sun"
            or abs(winding_number(np.asarray(light.position, np.float64), corners)) < WINDING_TOLERANCE
        ):
            out.append(i)
    return out
