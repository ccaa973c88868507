"""Geometry of the synthetic RoboCup hall (:mod:`viscompass.synthetic.hall.scene`): sizes, goals, grid.

Field frame: origin at the field centre, +x towards the opponent goal, +y left, z up, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F32 = np.float32


@dataclass(frozen=True)
class HallConfig:
    """Dimensions of the hall (metres). Defaults: RoboCup humanoid kid-size rules."""

    field_length: float = 9.0
    field_width: float = 6.0
    hall_length: float = 22.0
    hall_width: float = 16.0
    hall_height: float = 7.0
    camera_height: float = 0.45
    line_width: float = 0.05
    centre_circle_diameter: float = 1.5
    goal_width: float = 2.6  # between the posts
    goal_height: float = 1.2  # under the crossbar
    goal_depth: float = 0.6
    post_width: float = 0.1
    board_margin: float = 1.0  # boards this far outside the touch and goal lines
    board_height: float = 0.8
    panel_length: float = 2.0
    field_texel: float = 0.01

    @property
    def board_half(self) -> tuple[float, float]:
        """Half extents (x, y) of the rectangle of advertising boards."""
        return self.field_length / 2 + self.board_margin, self.field_width / 2 + self.board_margin


Box = tuple[tuple[float, float, float], tuple[float, float, float]]
Net = tuple[int, float, tuple[float, float], tuple[float, float]]


@dataclass(frozen=True)
class Goal:
    boxes: tuple[Box, ...]  # posts, crossbar, back bars: (lo, hi) corners
    nets: tuple[Net, ...]  # (normal axis, plane value, range on the 1st other axis, on the 2nd)


def goal_geometry(c: HallConfig) -> tuple[Goal, Goal]:
    """The two identical goals (point-symmetric about the field centre)."""
    a, gw, gh, pw, depth = c.field_length / 2, c.goal_width / 2, c.goal_height, c.post_width, c.goal_depth
    goals = []
    for s in (1.0, -1.0):
        x0 = a - c.line_width / 2
        front = sorted((s * x0, s * (x0 + pw)))
        back = sorted((s * (a + depth - 0.03), s * (a + depth)))
        span = sorted((s * x0, s * (a + depth)))
        raw = [
            (front, (gw, gw + pw), (0.0, gh + pw)),
            (front, (-gw - pw, -gw), (0.0, gh + pw)),
            (front, (-gw - pw, gw + pw), (gh, gh + pw)),
            (back, (-gw, gw), (gh - 0.03, gh)),
            (back, (gw - 0.03, gw), (0.0, gh)),
            (back, (-gw, -gw + 0.03), (0.0, gh)),
        ]
        boxes = tuple(((bx[0], by[0], bz[0]), (bx[1], by[1], bz[1])) for bx, by, bz in raw)
        lo, hi = (span[0], span[1]), (0.0, gh)
        nets = ((0, s * (a + depth), (-gw, gw), hi), (1, gw, lo, hi), (1, -gw, lo, hi), (2, gh, lo, (-gw, gw)))
        goals.append(Goal(boxes, nets))
    return goals[0], goals[1]


def along_side(
    name: str, px: NDArray[np.float32], py: NDArray[np.float32], half: tuple[float, float]
) -> tuple[NDArray[np.float32], float]:
    """Coordinate along a vertical side, left to right as seen from inside, and the side's length."""
    hx, hy = half
    if name == "east":
        return F32(hy) - py, 2 * hy
    if name == "west":
        return py + F32(hy), 2 * hy
    if name == "north":
        return px + F32(hx), 2 * hx
    return F32(hx) - px, 2 * hx


def field_grid(grid: tuple[int, int] = (10, 7), config: HallConfig | None = None) -> list[tuple[float, float]]:
    """Evenly spaced positions over the field, lines included: (10, 7) gives 1 m spacing, 70 places."""
    c = config or HallConfig()
    nx, ny = grid
    if nx < 1 or ny < 1:
        raise ValueError(f"grid {nx}x{ny} needs at least one position per axis")
    xs = np.linspace(-c.field_length / 2, c.field_length / 2, nx) if nx > 1 else np.zeros(1)
    ys = np.linspace(-c.field_width / 2, c.field_width / 2, ny) if ny > 1 else np.zeros(1)
    return [(round(float(x), 6), round(float(y), 6)) for y in ys for x in xs]
