"""A robot's walk through the rendered hall, with a simulated gyro and one fall (issue: fusion).

The robot walks between random waypoints on the field at walking speed, turning towards each with
a bounded yaw rate, and now and then turns on the spot. Its z gyro measures the true yaw rate
plus a constant bias and white noise (the angle random walk of a MEMS gyro,
:mod:`viscompass.synthetic.imu`). Once it falls: it
lies still for a few seconds and gets up turned by an amount the gyro never saw (the impact
saturates it) -- what the heading filter must recover from, with the symmetric field offering two
answers.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ...camera import CameraModel
from ..imu import GyroSpec, gyro_rates
from .game import random_game_conditions
from .scene import HallScene

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class WalkSpec:
    """Durations in s, rates in Hz, the gyro's bias in deg/min and noise density in deg/s/sqrt(Hz)."""

    seconds: float = 120.0
    compass_rate: float = 5.0
    gyro_rate: float = 100.0
    gyro_bias_deg_per_min: float = 5.0
    gyro_noise_density: float = 0.02
    speed: float = 0.25
    max_turn_rate_deg: float = 40.0
    fall_at: float | None = 70.0
    fall_turn_deg: float | None = None  # default: drawn from 60..300 degrees
    lying_seconds: float = 3.0
    margin: float = 0.6  # waypoints this far inside the field lines
    seed: int = 0

    @property
    def gyro(self) -> GyroSpec:
        """The walk's z gyro (:mod:`viscompass.synthetic.imu`)."""
        return GyroSpec(self.gyro_rate, self.gyro_bias_deg_per_min / 60.0, self.gyro_noise_density)


@dataclass(frozen=True)
class Walk:
    """Dense truth at the gyro rate and the compass frame times.

    ``heading`` is unwrapped (rad, CCW from the field's +x); ``gyro`` (rad/s) is what the
    gyro measured over each sample interval; ``frame_t`` are the times of the compass frames
    (none while the robot lies on the floor).
    """

    spec: WalkSpec
    t: F64
    x: F64
    y: F64
    heading: F64
    gyro: F64
    frame_t: F64
    fall_t: float | None
    stand_t: float | None
    fall_turn: float

    def pose_at(self, t: float) -> tuple[float, float, float]:
        i = int(np.clip(np.searchsorted(self.t, t), 0, self.t.size - 1))
        return float(self.x[i]), float(self.y[i]), float(self.heading[i])

    def heading_at(self, times: NDArray) -> F64:
        idx = np.clip(np.searchsorted(self.t, times), 0, self.t.size - 1)
        return self.heading[idx]


def plan_walk(spec: WalkSpec = WalkSpec(), field: tuple[float, float] = (9.0, 6.0)) -> Walk:
    """The truth trajectory and the gyro of a walk (deterministic per seed)."""
    rng = np.random.default_rng(spec.seed)
    dt = 1.0 / spec.gyro_rate
    n = int(round(spec.seconds * spec.gyro_rate)) + 1
    t = np.arange(n, dtype=np.float64) * dt
    half_x, half_y = field[0] / 2 - spec.margin, field[1] / 2 - spec.margin
    x, y, h = np.zeros(n), np.zeros(n), np.zeros(n)
    rate = np.zeros(n)
    h[0] = rng.uniform(0, 2 * math.pi)
    target = rng.uniform([-half_x, -half_y], [half_x, half_y])
    spin_until, spin_rate = -1.0, 0.0
    max_rate = math.radians(spec.max_turn_rate_deg)
    fall_t = spec.fall_at if spec.fall_at is not None and spec.fall_at < spec.seconds else None
    stand_t = None if fall_t is None else min(fall_t + spec.lying_seconds, spec.seconds)
    turn = (
        math.radians(spec.fall_turn_deg) if spec.fall_turn_deg is not None else rng.uniform(math.radians(60), math.radians(300))
    )
    fell = False
    for i in range(1, n):
        x[i], y[i], h[i] = x[i - 1], y[i - 1], h[i - 1]
        if fall_t is not None and fall_t <= t[i] < stand_t:  # lying on the floor
            if not fell:
                h[i] += turn  # the fall's turn: unseen by the gyro
                fell = True
            continue
        if t[i] < spin_until:
            rate[i] = spin_rate
        elif rng.random() < 0.1 * dt:  # now and then: turn on the spot for 1-3 s
            spin_until, spin_rate = t[i] + rng.uniform(1.0, 3.0), rng.choice([-1.0, 1.0]) * rng.uniform(0.4, 1.0) * max_rate
            rate[i] = spin_rate
        else:
            if np.hypot(target[0] - x[i], target[1] - y[i]) < 0.2:
                target = rng.uniform([-half_x, -half_y], [half_x, half_y])
            bearing = math.atan2(target[1] - y[i], target[0] - x[i])
            error = (bearing - h[i] + math.pi) % (2 * math.pi) - math.pi
            rate[i] = float(np.clip(2.0 * error, -max_rate, max_rate))
            if abs(error) < math.radians(30):
                x[i] += spec.speed * dt * math.cos(h[i])
                y[i] += spec.speed * dt * math.sin(h[i])
        h[i] += rate[i] * dt
    gyro = gyro_rates(rate, spec.gyro, rng)
    frames = np.arange(0.0, spec.seconds + 1e-9, 1.0 / spec.compass_rate)
    if fall_t is not None and stand_t is not None:  # stand_t is set with fall_t
        frames = frames[(frames < fall_t) | (frames >= stand_t)]
    return Walk(spec, t, x, y, h, gyro, frames, fall_t, stand_t, turn)


def render_walk(scene: HallScene, camera: CameraModel, walk: Walk, seed: int = 0) -> Iterator[tuple[float, NDArray[np.uint8]]]:
    """``(t, image)`` of each compass frame, with game conditions (light, blur, noise, people)."""
    rng = np.random.default_rng(seed)
    for t in walk.frame_t:
        x, y, heading = walk.pose_at(float(t))
        yield float(t), scene.render(camera, x, y, heading % (2 * math.pi), random_game_conditions(rng, scene.config), rng)
