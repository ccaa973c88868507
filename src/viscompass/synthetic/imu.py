"""A simulated MEMS z gyro: the true yaw rate plus a bias, its random walk and white noise.

What a robot's base IMU measures about its vertical axis, for the fusion benchmarks and tests
(the hall walk, the moving head). The noise model is the usual one of a MEMS gyro (IEEE Std
952, the angle random walk and the bias instability as a random walk): each sample is
``rate + b0 + b(t) + n``, with ``n`` white of density ``noise_density`` (its std per sample
``noise_density * sqrt(rate_hz)``) and ``b(t)`` a random walk of ``bias_walk`` per sqrt(s) --
the same two terms the heading filter models (``FilterSettings.gyro_noise_density`` and
``bias_walk``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class GyroSpec:
    """A z gyro: ``rate_hz`` samples a second, a constant ``bias_deg_s`` (deg/s), white noise of
    ``noise_density`` (deg/s/sqrt(Hz)) and a bias random walk of ``bias_walk`` (deg/s/sqrt(s)).

    The defaults are a consumer MEMS gyro after a turn-on calibration at rest (e.g. a BMI088:
    0.014 deg/s/sqrt(Hz)): 5 degrees a minute of bias, no bias walk.
    """

    rate_hz: float = 100.0
    bias_deg_s: float = 5.0 / 60.0
    noise_density: float = 0.02
    bias_walk: float = 0.0

    def __post_init__(self) -> None:
        if not (self.rate_hz > 0 and self.noise_density >= 0 and self.bias_walk >= 0 and math.isfinite(self.bias_deg_s)):
            raise ValueError("a gyro needs rate_hz > 0, noise_density >= 0, bias_walk >= 0 and a finite bias")


def gyro_rates(true_rate: NDArray[np.floating], spec: GyroSpec, rng: np.random.Generator) -> F64:
    """What the gyro measures (rad/s) for the true z rates ``true_rate`` (rad/s), one per sample at ``spec.rate_hz``.

    Examples
    --------
    >>> spec = GyroSpec(rate_hz=200.0, bias_deg_s=0.5, noise_density=0.0)
    >>> np.degrees(gyro_rates(np.zeros(3), spec, np.random.default_rng(0))).round(6).tolist()
    [0.5, 0.5, 0.5]
    """
    rate = np.asarray(true_rate, dtype=np.float64).reshape(-1)
    noise = math.radians(spec.noise_density) * math.sqrt(spec.rate_hz)
    measured = rate + math.radians(spec.bias_deg_s) + rng.normal(0.0, noise, rate.size)
    if spec.bias_walk > 0:
        step = math.radians(spec.bias_walk) * math.sqrt(1.0 / spec.rate_hz)
        measured += np.cumsum(rng.normal(0.0, step, rate.size))
    return measured


def yaw_rate(times: NDArray[np.floating], track_t: NDArray[np.floating], track_heading: NDArray[np.floating]) -> F64:
    """The true z rate (rad/s) at ``times`` of a heading track (``track_heading`` at ``track_t``,
    rad, any wrapping): the slope of the unwrapped track, linear between its samples; before the
    first and after the last sample, the slope of the first or last segment."""
    t = np.asarray(track_t, dtype=np.float64)
    h = np.unwrap(np.asarray(track_heading, dtype=np.float64))
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("a heading track needs two or more samples in increasing time")
    slopes = np.diff(h) / np.diff(t)
    i = np.clip(np.searchsorted(t, np.asarray(times, dtype=np.float64), side="right") - 1, 0, slopes.size - 1)
    return slopes[i]
