"""The dynamic ground of the UAV sequences: moving vehicles and drifting cloud shadows.

Vehicles are drawn into the ground texture (photo pixels), so they move over the ground
independently of the camera; cloud shadows are a periodic low-frequency shade field drifting
with the wind, warped into each frame with the frame's own homography.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

F32 = np.float32
F64 = NDArray[np.float64]

#: Body colours of cars seen from above (BGR): white, silver, grey, black, red, blue, dark green.
CAR_COLOURS = ((232, 234, 236), (185, 185, 190), (120, 120, 125), (38, 38, 42), (40, 45, 175), (140, 75, 35), (50, 80, 45))


@dataclass(frozen=True)
class Vehicle:
    """A car-like sprite driving along a straight line through ``centre`` (photo pixels).

    ``colour`` is premultiplied by ``alpha``; ``shadow`` is the darkening it casts (0-1). All
    three are already rotated to the driving direction; ``anchor`` is the sprite pixel at the
    vehicle's centre.
    """

    colour: NDArray[np.float32]  # (h, w, 3)
    alpha: NDArray[np.float32]  # (h, w)
    shadow: NDArray[np.float32]  # (h, w)
    anchor: tuple[float, float]
    centre: tuple[float, float]
    direction: tuple[float, float]  # unit vector, photo pixels
    speed_px: float  # photo pixels per second
    span_px: float  # drives from -span to +span along its line, then starts over
    start_px: float

    def position(self, t: float) -> tuple[float, float]:
        """Photo-pixel position of the vehicle's centre at time ``t`` (s)."""
        s = (self.start_px + self.speed_px * t + self.span_px) % (2.0 * self.span_px) - self.span_px
        return self.centre[0] + s * self.direction[0], self.centre[1] + s * self.direction[1]


def _sprite(photo: NDArray[np.uint8], rng: np.random.Generator, length: float, width: float) -> tuple[NDArray, NDArray]:
    """A vehicle seen from above, pointing along +x: premultiplied colour and alpha, unrotated.

    Body colour from :data:`CAR_COLOURS` textured with a patch of the photo itself, darker
    windscreen and rear window, a lighter roof and a dark outline.
    """
    h, w = int(math.ceil(width)) + 4, int(math.ceil(length)) + 4
    xs, ys = np.meshgrid(np.arange(w, dtype=F32) - (w - 1) / 2, np.arange(h, dtype=F32) - (h - 1) / 2)
    inside = np.minimum(length / 2 - np.abs(xs), width / 2 - np.abs(ys))
    alpha = np.clip(inside + 0.5, 0.0, 1.0)
    ph, pw = photo.shape[:2]
    v0, u0 = int(rng.integers(0, ph - h)), int(rng.integers(0, pw - w))
    patch = photo[v0 : v0 + h, u0 : u0 + w].astype(F32)
    texture = patch - patch.mean(axis=(0, 1))
    body = np.asarray(CAR_COLOURS[int(rng.integers(len(CAR_COLOURS)))], F32)
    colour = body + 0.35 * texture
    along = xs / (length / 2)  # +1 at the front
    glass = ((along > 0.2) & (along < 0.5)) | ((along < -0.55) & (along > -0.8))
    roof = (along >= -0.55) & (along <= 0.2) & (np.abs(ys) < 0.38 * width)
    colour[glass & (np.abs(ys) < 0.42 * width)] = colour[glass & (np.abs(ys) < 0.42 * width)] * 0.25 + 15.0
    colour[roof] = colour[roof] * 1.08 + 6.0
    edge = np.clip(1.5 - inside, 0.0, 1.0)[..., None]  # darker rim, the body's rounded sides
    colour = np.clip(colour * (1.0 - 0.45 * edge), 0.0, 255.0)
    return (colour * alpha[..., None]).astype(F32), alpha.astype(F32)


def make_vehicles(
    photo: NDArray[np.uint8],
    gsd: float,
    rng: np.random.Generator,
    reach_m: float,
    count: int = 8,
    sun: tuple[float, float] | None = None,
) -> list[Vehicle]:
    """``count`` vehicles at 5-15 m/s on straight lines crossing the ground within ``reach_m`` of the centre.

    Each drives from ``-span`` to ``+span`` along its line (beyond the camera's reach) and
    starts over. ``sun`` is the shadow offset in metres (east, north); random when ``None``.
    """
    ph, pw = photo.shape[:2]
    if sun is None:
        angle = rng.uniform(0.0, 2.0 * math.pi)
        sun = (0.9 * math.cos(angle), 0.9 * math.sin(angle))
    shadow_shift = (sun[0] / gsd, -sun[1] / gsd)  # photo pixels (v grows southwards)
    span = (reach_m + 10.0) / gsd
    vehicles = []
    for _ in range(count):
        big = rng.random() < 0.15
        length = rng.uniform(7.0, 11.0) if big else rng.uniform(3.8, 5.0)
        width = rng.uniform(2.3, 2.6) if big else rng.uniform(1.7, 1.95)
        colour, alpha = _sprite(photo, rng, length / gsd, width / gsd)
        heading = rng.uniform(0.0, 2.0 * math.pi)
        radius = 0.5 * reach_m / gsd * math.sqrt(rng.random())
        bearing = rng.uniform(0.0, 2.0 * math.pi)
        centre = ((pw - 1) / 2 + radius * math.cos(bearing), (ph - 1) / 2 + radius * math.sin(bearing))
        direction = (math.cos(heading), math.sin(heading))
        rotated = _rotate_sprite(colour, alpha, heading, shadow_shift)
        vehicles.append(
            Vehicle(
                *rotated,
                centre=centre,
                direction=direction,
                speed_px=float(rng.uniform(5.0, 15.0) / gsd),
                span_px=span,
                start_px=float(rng.uniform(-span, span)),
            )
        )
    return vehicles


def _rotate_sprite(
    colour: NDArray[np.float32], alpha: NDArray[np.float32], heading: float, shadow_shift: tuple[float, float]
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32], tuple[float, float]]:
    """Rotate a sprite to ``heading`` (rad, photo pixel axes) and add its soft shadow."""
    h, w = alpha.shape
    side = int(math.ceil(math.hypot(h, w) + 2 * math.hypot(*shadow_shift))) + 6
    c = (side - 1) / 2.0
    m = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), -math.degrees(heading), 1.0)
    m[:, 2] += (c - (w - 1) / 2.0, c - (h - 1) / 2.0)
    rgba = np.dstack([colour, alpha])
    rotated = cv2.warpAffine(rgba, m, (side, side), flags=cv2.INTER_LINEAR, borderValue=(0, 0, 0, 0))
    shift = np.array([[1.0, 0.0, shadow_shift[0]], [0.0, 1.0, shadow_shift[1]]])
    shadow = cv2.warpAffine(rotated[..., 3], shift, (side, side), flags=cv2.INTER_LINEAR)
    shadow = cv2.GaussianBlur(shadow, (0, 0), 0.8) * 0.6
    return np.ascontiguousarray(rotated[..., :3]), np.ascontiguousarray(rotated[..., 3]), shadow, (c, c)


def draw_vehicles(ground: NDArray[np.uint8], vehicles: list[Vehicle], t: float) -> NDArray[np.uint8]:
    """``ground`` (modified in place) with every vehicle at its position at time ``t``."""
    gh, gw = ground.shape[:2]
    for vehicle in vehicles:
        u, v = vehicle.position(t)
        sh, sw = vehicle.alpha.shape
        left, top = u - vehicle.anchor[0], v - vehicle.anchor[1]
        u0, v0 = int(math.floor(left)), int(math.floor(top))
        fu, fv = left - u0, top - v0
        a0, b0 = max(u0, 0), max(v0, 0)
        a1, b1 = min(u0 + sw + 1, gw), min(v0 + sh + 1, gh)
        if a0 >= a1 or b0 >= b1:
            continue
        m = np.array([[1.0, 0.0, fu + u0 - a0], [0.0, 1.0, fv + v0 - b0]])
        size = (a1 - a0, b1 - b0)
        colour = cv2.warpAffine(vehicle.colour, m, size, flags=cv2.INTER_LINEAR)
        alpha = cv2.warpAffine(vehicle.alpha, m, size, flags=cv2.INTER_LINEAR)[..., None]
        shadow = cv2.warpAffine(vehicle.shadow, m, size, flags=cv2.INTER_LINEAR)[..., None]
        roi = ground[b0:b1, a0:a1].astype(F32)
        roi = roi * (1.0 - shadow) * (1.0 - alpha) + colour
        ground[b0:b1, a0:a1] = np.clip(roi + 0.5, 0, 255).astype(np.uint8)
    return ground


@dataclass(frozen=True)
class CloudShadows:
    """A periodic shade field (1 = sunlit) of ``cell_m`` metres per cell drifting with ``wind`` (m/s)."""

    shade: NDArray[np.float32]
    cell_m: float
    wind: tuple[float, float]
    offset: tuple[float, float]

    def world_to_cells(self, t: float) -> F64:
        """3x3 map of ground metres to shade-field cells at time ``t`` (the field moves with the wind)."""
        ox = self.offset[0] + self.wind[0] * t
        oy = self.offset[1] + self.wind[1] * t
        c = self.cell_m
        return np.array([[1.0 / c, 0.0, -ox / c], [0.0, -1.0 / c, oy / c], [0.0, 0.0, 1.0]])

    def render(self, ground_to_image: F64, size: tuple[int, int], t: float, step: int = 4) -> NDArray[np.float32]:
        """The shade seen in an image of ``size`` (w, h) whose ground->image homography is given.

        Warped at ``1/step`` of the resolution and enlarged: the field is smooth at that scale.
        """
        w, h = size
        small = (-(-w // step), -(-h // step))
        centre = (step - 1) / 2.0  # a small pixel's centre in full-size pixels
        small_to_full = np.array([[step, 0.0, centre], [0.0, step, centre], [0.0, 0.0, 1.0]])
        small_to_cells = self.world_to_cells(t) @ np.linalg.inv(ground_to_image) @ small_to_full
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        shade = cv2.warpPerspective(self.shade, small_to_cells, small, flags=flags, borderMode=cv2.BORDER_WRAP)
        shade = cv2.resize(shade, (small[0] * step, small[1] * step), interpolation=cv2.INTER_LINEAR)
        return cast(NDArray[np.float32], shade[:h, :w])


def make_clouds(rng: np.random.Generator, cells: int = 256, cell_m: float = 2.0) -> CloudShadows:
    """Cloud shadows: 20-40 % darkening over about 40 % of the ground, patches of 50-150 m, wind 3-8 m/s.

    The field is band-limited noise made periodic by construction (filtered in the Fourier
    domain), so it tiles without seams as the wind carries it across the photo.
    """
    noise = rng.standard_normal((cells, cells))
    fy = np.fft.fftfreq(cells, d=cell_m)[:, None]
    fx = np.fft.rfftfreq(cells, d=cell_m)[None, :]
    scale = rng.uniform(50.0, 150.0)  # metres
    spectrum = np.fft.rfft2(noise) * np.exp(-((fx**2 + fy**2) * scale**2) * 2.0)
    field = np.fft.irfft2(spectrum, s=(cells, cells))
    field = (field - field.mean()) / (field.std() + 1e-12)
    cover = np.clip((field - 0.25) / 0.6, 0.0, 1.0)
    cover = cover * cover * (3.0 - 2.0 * cover)  # smoothstep: soft penumbra
    depth = rng.uniform(0.2, 0.4)
    wind_speed, wind_dir = rng.uniform(3.0, 8.0), rng.uniform(0.0, 2.0 * math.pi)
    return CloudShadows(
        shade=(1.0 - depth * cover).astype(F32),
        cell_m=cell_m,
        wind=(wind_speed * math.cos(wind_dir), wind_speed * math.sin(wind_dir)),
        offset=(float(rng.uniform(0, cells * cell_m)), float(rng.uniform(0, cells * cell_m))),
    )
