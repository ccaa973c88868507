"""Game conditions of the synthetic hall: light, colour cast, blur, noise, people.

Map images are recorded before a game and have none of these; test images draw them with
:func:`random_game_conditions`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import textures as tx
from .geometry import HallConfig
from .raycast import F32, motion_blur


@dataclass(frozen=True)
class Person:
    """A spectator, coach or referee: a camera-facing billboard standing at (x, y)."""

    x: float
    y: float
    height: float = 1.75
    shirt: int = 0  # board panel whose crop makes the shirt
    trousers: int = 1
    skin: tuple[float, float, float] = (120.0, 150.0, 200.0)  # BGR
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)  # BGR gains of the shirt's photo crop


@dataclass(frozen=True)
class GameConditions:
    """Conditions of a game that the map images (recorded before it) do not have."""

    gain: float = 1.0
    offset: float = 0.0
    colour_cast: tuple[float, float, float] = (1.0, 1.0, 1.0)  # BGR gains
    wall_light: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)  # east, north, west, south
    blur_length: float = 0.0  # motion blur, pixels
    blur_angle: float = 0.0  # rad
    noise_sigma: float = 0.0  # sensor noise, grey levels
    people: tuple[Person, ...] = ()


def random_game_conditions(rng: np.random.Generator, config: HallConfig | None = None) -> GameConditions:
    """Draw light, colour cast, light direction, blur, noise and 0-6 people (+ maybe a referee)."""
    config = config or HallConfig()
    light = rng.uniform(0.0, 2.0 * math.pi)
    strength = rng.uniform(0.0, 0.3)
    normals = (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi)  # directions the walls face from the field
    east, north, west, south = (float(1.0 + strength * math.cos(n - light)) for n in normals)
    people = [_background_person(rng, config) for _ in range(int(rng.integers(0, 7)))]
    if rng.random() < 0.25:  # someone at the touch line
        bx, by = config.board_half
        y = float(rng.choice([-1.0, 1.0]) * rng.uniform(config.field_width / 2 + 0.4, by - 0.1))
        people.append(_person(rng, float(rng.uniform(-config.field_length / 2, config.field_length / 2)), y))
    return GameConditions(
        gain=float(rng.uniform(0.75, 1.25)),
        offset=float(rng.uniform(-15.0, 15.0)),
        colour_cast=_bgr(rng.uniform(0.92, 1.08, 3)),
        wall_light=(east, north, west, south),
        blur_length=float(rng.uniform(0.0, 5.0)),
        blur_angle=float(rng.uniform(0.0, math.pi)),
        noise_sigma=float(rng.uniform(0.0, 4.0)),
        people=tuple(people),
    )


def _background_person(rng: np.random.Generator, config: HallConfig) -> Person:
    """A person between the boards and the walls (uniform over that ring)."""
    bx, by = config.board_half
    hx, hy = config.hall_length / 2 - 0.5, config.hall_width / 2 - 0.5
    while True:
        x, y = rng.uniform(-hx, hx), rng.uniform(-hy, hy)
        if abs(x) > bx + 0.4 or abs(y) > by + 0.4:
            return _person(rng, float(x), float(y))


def _person(rng: np.random.Generator, x: float, y: float) -> Person:
    n = tx.PANEL_GRID[0] * tx.PANEL_GRID[1]
    shirt, trousers = (int(v) for v in rng.choice(n, 2, replace=False))
    tone = rng.uniform(0.45, 1.1)
    skin = (float(95 * tone + 20), float(130 * tone + 15), float(185 * tone + 10))
    tint = _bgr(rng.uniform(0.35, 1.15, 3))
    return Person(x, y, float(rng.uniform(1.55, 1.9)), shirt, trousers, skin, tint)


def _bgr(values: NDArray[np.float64]) -> tuple[float, float, float]:
    b, g, r = (float(v) for v in values)
    return b, g, r


def apply_game_conditions(
    image: NDArray[np.float32], game: GameConditions | None, rng: np.random.Generator | None
) -> NDArray[np.uint8]:
    """Light gain, offset and colour cast, motion blur and sensor noise; to uint8."""
    if game is None:
        return np.clip(image + 0.5, 0, 255).astype(np.uint8)
    lit = image * (game.gain * np.asarray(game.colour_cast, F32)) + game.offset
    out = motion_blur(np.ascontiguousarray(lit, dtype=F32), game.blur_length, game.blur_angle)
    if game.noise_sigma > 0:
        rng = rng or np.random.default_rng(0)
        out = out + rng.normal(0.0, game.noise_sigma, out.shape).astype(F32)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)
