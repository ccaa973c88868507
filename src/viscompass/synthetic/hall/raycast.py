"""Vectorised ray casting helpers for :mod:`viscompass.synthetic.hall.scene`.

Rays are float32 arrays of shape (N, 3) in the field frame (x, y, z up, metres). A *hit
buffer* keeps, per ray, the distance of the nearest surface found so far, the texture it
belongs to and the texel coordinates to sample there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from ...camera import CameraModel

F32 = np.float32
Index = NDArray[np.intp] | slice


@dataclass(frozen=True)
class Rays:
    """Ray directions as three contiguous component arrays (faster than an (N, 3) array)."""

    x: NDArray[np.float32]
    y: NDArray[np.float32]
    z: NDArray[np.float32]

    def __len__(self) -> int:
        return len(self.x)

    def take(self, idx: Index) -> Rays:
        return Rays(self.x[idx], self.y[idx], self.z[idx])

    def component(self, axis: int) -> NDArray[np.float32]:
        return (self.x, self.y, self.z)[axis]


@dataclass(frozen=True)
class CameraRays:
    """Per-camera constants: base-frame pixel rays and what is needed to cull by window."""

    base: Rays  # unit rays of the pixels in the robot base frame
    pixel_angle: NDArray[np.float32]  # (H*W,) angle between neighbouring pixels' rays (rad)
    col_range: NDArray[np.float64]  # (W, 2) min/max undistorted x/z over each column
    row_range: NDArray[np.float64]  # (H, 2) min/max undistorted y/z over each row
    base_to_optical: NDArray[np.float64]  # optical = base @ base_to_optical
    width: int
    height: int

    @classmethod
    def of(cls, camera: CameraModel) -> CameraRays:
        """Compute the rays of every pixel; lens distortion comes from ``camera.rays``."""
        w, h = camera.width, camera.height
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        pixels = np.column_stack([u.ravel(), v.ravel()])
        rays = camera.rays(pixels)
        grid = rays.reshape(h, w, 3)
        chord = np.linalg.norm(np.diff(grid, axis=1), axis=2)
        angle = np.concatenate([chord, chord[:, -1:]], axis=1)
        xy = camera.normalized_points(pixels).reshape(h, w, 2)
        return cls(
            base=Rays(*(np.ascontiguousarray(rays[:, k], dtype=F32) for k in range(3))),
            pixel_angle=angle.ravel().astype(F32),
            col_range=np.stack([xy[:, :, 0].min(axis=0), xy[:, :, 0].max(axis=0)], axis=1),
            row_range=np.stack([xy[:, :, 1].min(axis=1), xy[:, :, 1].max(axis=1)], axis=1),
            base_to_optical=camera.optical_to_base(),
            width=w,
            height=h,
        )

    def turned(self, heading: float) -> Rays:
        """The rays in the field frame for a robot facing ``heading`` (rad, CCW)."""
        c, s = F32(np.cos(heading)), F32(np.sin(heading))
        return Rays(c * self.base.x - s * self.base.y, s * self.base.x + c * self.base.y, self.base.z)

    def window(self, points: NDArray[np.float64], origin: NDArray[np.float64], heading_rot: NDArray[np.float64]) -> Index:
        """Indices of the pixels that may see the convex hull of world ``points``.

        A superset: the rectangle of rows and columns whose undistorted coordinates overlap the
        points' projected bounding box. None when all points are behind the camera, all pixels
        when some are.
        """
        optical = ((points - origin) @ heading_rot) @ self.base_to_optical
        if np.all(optical[:, 2] < 0.05):
            return np.zeros(0, np.intp)
        if np.any(optical[:, 2] < 0.05):  # straddles the camera plane: unbounded on screen
            return slice(None)
        xn, yn = optical[:, 0] / optical[:, 2], optical[:, 1] / optical[:, 2]
        cols = np.flatnonzero((self.col_range[:, 1] >= xn.min()) & (self.col_range[:, 0] <= xn.max()))
        rows = np.flatnonzero((self.row_range[:, 1] >= yn.min()) & (self.row_range[:, 0] <= yn.max()))
        if cols.size == 0 or rows.size == 0:
            return np.zeros(0, np.intp)
        r = np.arange(rows[0], rows[-1] + 1)
        c = np.arange(cols[0], cols[-1] + 1)
        return (r[:, None] * self.width + c[None, :]).ravel()


class HitBuffer:
    """Nearest surface per ray: distance ``t``, texture id, texel ``u, v``, brightness ``shade``."""

    def __init__(self, n: int):
        self.t = np.full(n, np.inf, F32)
        self.tex = np.full(n, -1, np.int16)
        self.u = np.zeros(n, F32)
        self.v = np.zeros(n, F32)
        self.shade = np.ones(n, F32)

    def set(self, idx: Index, tex: int, u: NDArray, v: NDArray, shade: float | NDArray = 1.0) -> None:
        """Write texture coordinates for rays whose distance is already stored."""
        self.tex[idx] = tex
        self.u[idx] = u
        self.v[idx] = v
        self.shade[idx] = shade

    def closer(self, idx: Index, t: NDArray[np.float32], ok: NDArray[np.bool_]) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
        """Keep ``t`` where ``ok`` and nearer than the stored hit; returns (ray ids, selector)."""
        ids = np.arange(len(self.t))[idx] if isinstance(idx, slice) else idx
        sel = ok & (t > 1e-4) & (t < self.t[ids])
        self.t[ids[sel]] = t[sel]
        return ids[sel], sel


def safe(a: NDArray[np.float32]) -> NDArray[np.float32]:
    """Ray components with zeros nudged away, so divisions give huge distances, not NaN."""
    return np.where(np.abs(a) < 1e-9, F32(1e-9), a)


def box_hit(
    origin: tuple[float, float, float], d: Rays, lo: tuple[float, float, float], hi: tuple[float, float, float]
) -> tuple[NDArray[np.float32], NDArray[np.intp], NDArray[np.bool_]]:
    """Slab test of rays against an axis-aligned box: entry distance, entry-face axis, hit."""
    near, far = [], []
    for k in range(3):
        inv = 1.0 / safe(d.component(k))
        t1, t2 = (F32(lo[k] - origin[k])) * inv, (F32(hi[k] - origin[k])) * inv
        near.append(np.minimum(t1, t2))
        far.append(np.maximum(t1, t2))
    t_in = np.maximum(np.maximum(near[0], near[1]), near[2])
    t_out = np.minimum(np.minimum(far[0], far[1]), far[2])
    axis = np.where(near[0] >= t_in, 0, np.where(near[1] >= t_in, 1, 2))
    return t_in, axis, (t_in <= t_out) & (t_in > 1e-4)


def axis_plane_hit(
    origin: tuple[float, float, float], d: Rays, axis: int, value: float
) -> tuple[NDArray[np.float32], list[NDArray[np.float32]]]:
    """Distance to the plane ``p[axis] = value`` (inf behind) and the hit points' components."""
    t = F32(value - origin[axis]) / safe(d.component(axis))
    t = np.where(t > 0, t, F32(np.inf))
    return t, [F32(origin[k]) + t * d.component(k) for k in range(3)]


def sample(texture: NDArray[np.uint8], u: NDArray, v: NDArray, border: int) -> NDArray[np.float32]:
    """Bilinear texture samples at texel coordinates (cv2.remap), shape (len(u), channels)."""
    n = len(u)
    cols = 1024  # cv2.remap needs maps narrower than 32767 columns
    rows = -(-n // cols)
    mu = np.zeros(rows * cols, F32)
    mv = np.zeros(rows * cols, F32)
    mu[:n], mv[:n] = u, v
    out = cv2.remap(texture, mu.reshape(rows, cols), mv.reshape(rows, cols), cv2.INTER_LINEAR, borderMode=border)
    return out.reshape(rows * cols, -1)[:n].astype(F32)


def motion_blur(image: NDArray[np.float32], length: float, angle: float) -> NDArray[np.float32]:
    """Blur along a line of ``length`` pixels in direction ``angle`` (rad, image x to the right)."""
    if length < 1.0:
        return image
    size = int(np.ceil(length)) | 1
    kernel = np.zeros((size, size), np.float32)
    c = (size - 1) / 2.0
    dx, dy = 0.5 * (length - 1) * np.cos(angle), 0.5 * (length - 1) * np.sin(angle)
    shift = 4
    p0 = (round((c - dx) * 16), round((c - dy) * 16))
    p1 = (round((c + dx) * 16), round((c + dy) * 16))
    cv2.line(kernel, p0, p1, 1.0, 1, cv2.LINE_AA, shift)
    if kernel.sum() <= 0:  # pragma: no cover - a line always has pixels
        return image
    return cast(NDArray[np.float32], cv2.filter2D(image, -1, kernel / kernel.sum(), borderType=cv2.BORDER_REFLECT))
