"""Camera matrices: world-to-view and view-to-clip (OpenGL conventions, column vectors).

Matrices are 4x4 float64 numpy arrays, row-major as written on paper: a point ``p`` maps
to ``M @ [p, 1]``.  The clip space is OpenGL's (x, y, z in [-1, 1] after the divide).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """World-to-view matrix of a camera at ``eye`` looking at ``target`` (view looks down -Z)."""
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    norm = np.linalg.norm(forward)
    if norm < 1e-12:
        raise ValueError("camera position and target coincide")
    forward /= norm
    up = np.asarray(up, dtype=np.float64)
    if abs(np.dot(forward, up / np.linalg.norm(up))) > 0.999:
        up = np.array([0.0, 1.0, 0.0]) if abs(forward[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    side = np.cross(forward, up)
    side /= np.linalg.norm(side)
    true_up = np.cross(side, forward)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = side, true_up, -forward
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection; ``fov_y`` is the full vertical angle in radians."""
    f = 1.0 / np.tan(fov_y / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(left, right, bottom, top, near, far) -> np.ndarray:
    m = np.eye(4)
    m[0, 0] = 2.0 / (right - left)
    m[1, 1] = 2.0 / (top - bottom)
    m[2, 2] = -2.0 / (far - near)
    m[0, 3] = -(right + left) / (right - left)
    m[1, 3] = -(top + bottom) / (top - bottom)
    m[2, 3] = -(far + near) / (far - near)
    return m


@dataclass
class View:
    """What one frame is seen through: matrices and the pixel size of the target."""

    width: int
    height: int
    view_matrix: np.ndarray  # world -> view
    proj_matrix: np.ndarray  # view -> clip

    def __post_init__(self):
        self.view_matrix = np.asarray(self.view_matrix, dtype=np.float64).reshape(4, 4)
        self.proj_matrix = np.asarray(self.proj_matrix, dtype=np.float64).reshape(4, 4)

    @property
    def view_proj(self) -> np.ndarray:
        return self.proj_matrix @ self.view_matrix

    @cached_property
    def inverse_view(self) -> np.ndarray:
        """View -> world, worked out once per view (a frame asks for the eye about ten times, and a 4x4
        ``np.linalg.inv`` cost up to 2 ms a call on the busy 2-core machine).  Views are never changed in place."""
        inv = np.linalg.inv(self.view_matrix)
        inv.flags.writeable = False
        return inv

    @cached_property
    def inverse_proj(self) -> np.ndarray:
        """Clip -> view, once per view (as :attr:`inverse_view`)."""
        inv = np.linalg.inv(self.proj_matrix)
        inv.flags.writeable = False
        return inv

    @property
    def position(self) -> np.ndarray:
        """Camera position in world space."""
        return self.inverse_view[:3, 3].copy()

    @property
    def is_perspective(self) -> bool:
        return abs(self.proj_matrix[3, 3]) < 0.5

    def pixel_rays(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space ray origins and unit directions through pixel centres, (H, W, 3), row 0 at the top."""
        h, w = self.height, self.width
        xs = (np.arange(w) + 0.5) / w * 2.0 - 1.0
        ys = 1.0 - (np.arange(h) + 0.5) / h * 2.0
        ndc_x, ndc_y = np.meshgrid(xs, ys)
        inv = np.linalg.inv(self.view_proj)

        def unproject(z):
            clip = np.stack([ndc_x, ndc_y, np.full_like(ndc_x, z), np.ones_like(ndc_x)], axis=-1)
            p = clip @ inv.T
            return p[..., :3] / p[..., 3:4]

        near, far = unproject(-1.0), unproject(0.5)
        d = far - near
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        return near, d

    def project(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) to pixel coordinates (..., 2) with row 0 at the top (x right, y down)."""
        p = np.concatenate([points, np.ones(points.shape[:-1] + (1,))], axis=-1) @ self.view_proj.T
        ndc = p[..., :2] / p[..., 3:4]
        x = (ndc[..., 0] + 1.0) * 0.5 * self.width
        y = (1.0 - ndc[..., 1]) * 0.5 * self.height
        return np.stack([x, y], axis=-1)


def parse_size(text) -> tuple[int, int]:
    """``"640x480"`` (any case of ``x``) -> ``(640, 480)``; a ``ValueError`` in one line otherwise.

    The one reader of an image size for the command line, sweep files and the scripts.
    """
    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise ValueError(f"size must look like 640x480, got {text!r}") from None
    if w < 1 or h < 1:
        raise ValueError(f"size must be positive, got {text!r}")
    return w, h
