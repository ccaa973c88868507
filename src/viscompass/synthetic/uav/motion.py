"""UAV flights of the relative-compass paper's outdoor scenarios (section 4.2): hover and turn.

A flight is sampled on a fine time grid and interpolated, so a frame's pose and the poses
during its exposure (for motion blur) come from one smooth trajectory. The amplitudes come from a
:class:`MotionProfile`. ``calm`` is a small multirotor in calm air: a hover drifts 0.5-1 m with
< 0.5 deg of yaw wobble; a turning flight yaws at 10-40 deg/s with changes of direction, drifts a
few metres and climbs or sinks by up to 10 %; both have 0.5-1 deg of roll/pitch jitter at a few
hertz. ``agile`` is the same aircraft in gusty air flown by a hurried pilot: 20-70 deg/s, 1.5-3 deg
of roll/pitch shake up to 6 Hz, 3-6 m of drift and 20 % of climb -- real flights, and the
project's held-out ones, look more like this, and a tilt change between two frames is what the
included-angle method is most sensitive to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .camera import UavPose

F64 = NDArray[np.float64]

#: Sampling rate of the fine grid the flight is interpolated from, Hz.
GRID_HZ = 400.0


@dataclass(frozen=True)
class MotionProfile:
    """Ranges a flight's amplitudes are drawn from (degrees, metres, hertz); ``climb`` is relative."""

    yaw_rate_deg: tuple[float, float] = (10.0, 40.0)
    tilt_deg: tuple[float, float] = (0.5, 1.0)
    tilt_hz: tuple[float, float] = (1.0, 4.0)
    drift_m: tuple[float, float] = (1.5, 3.0)  # turning
    climb: float = 0.10  # turning, relative
    hover_drift_m: tuple[float, float] = (0.5, 1.0)
    hover_climb: tuple[float, float] = (0.3, 0.01)  # metres, and relative: the smaller of the two
    wobble_deg: tuple[float, float] = (0.2, 0.45)  # a hover's yaw wobble

    @property
    def max_drift_m(self) -> float:
        """Largest horizontal drift from the start, metres."""
        return max(self.drift_m[1], self.hover_drift_m[1])

    @property
    def max_tilt(self) -> float:
        """Largest roll or pitch, rad."""
        return math.radians(self.tilt_deg[1])


#: Motion profiles by name; ``calm`` is the default and keeps the flights of earlier versions.
MOTIONS: dict[str, MotionProfile] = {
    "calm": MotionProfile(),
    "agile": MotionProfile(
        yaw_rate_deg=(20.0, 70.0),
        tilt_deg=(1.5, 3.0),
        tilt_hz=(0.5, 6.0),
        drift_m=(3.0, 6.0),
        climb=0.2,
        hover_drift_m=(1.0, 2.5),
        hover_climb=(1.0, 0.03),
        wobble_deg=(0.5, 1.5),
    ),
}


@dataclass(frozen=True)
class Trajectory:
    """A flight on a fine time grid: position (m), altitude (m), yaw/pitch/roll (rad)."""

    t: F64
    x: F64
    y: F64
    altitude: F64
    yaw: F64  # world yaw, unwrapped
    pitch: F64
    roll: F64

    def pose(self, t: float) -> UavPose:
        """The pose at time ``t`` (s), linearly interpolated on the grid."""
        values = [float(np.interp(t, self.t, a)) for a in (self.x, self.y, self.altitude, self.yaw, self.pitch, self.roll)]
        return UavPose(*values)

    def yaw_at(self, times: F64) -> F64:
        """World yaw (rad, unwrapped) at ``times``."""
        return np.interp(times, self.t, self.yaw)


def wander(rng: np.random.Generator, t: F64, amplitude: float, f_lo: float, f_hi: float, terms: int = 3) -> F64:
    """A smooth random signal: a sum of sinusoids in ``[f_lo, f_hi]`` Hz, peak ``|value| = amplitude``."""
    freqs = rng.uniform(f_lo, f_hi, terms)
    phases = rng.uniform(0.0, 2.0 * math.pi, terms)
    weights = rng.uniform(0.5, 1.0, terms)
    signal = (weights[:, None] * np.sin(2.0 * math.pi * freqs[:, None] * t[None, :] + phases[:, None])).sum(axis=0)
    peak = float(np.abs(signal).max())
    return signal * (amplitude / peak) if peak > 0 else signal


def _grid(seconds: float, pad: float = 0.25) -> F64:
    """Fine time grid covering ``[-pad, seconds + pad]`` (room for exposures at the ends)."""
    n = int(math.ceil((seconds + 2 * pad) * GRID_HZ)) + 1
    return np.linspace(-pad, seconds + pad, n)


def _jitter(rng: np.random.Generator, t: F64, profile: MotionProfile) -> tuple[F64, F64]:
    """Roll and pitch jitter (calm: 0.5-1 deg at 1-4 Hz, the attitude loop working against gusts)."""
    pitch = wander(rng, t, math.radians(rng.uniform(*profile.tilt_deg)), *profile.tilt_hz)
    roll = wander(rng, t, math.radians(rng.uniform(*profile.tilt_deg)), *profile.tilt_hz)
    return pitch, roll


def hover(seconds: float, altitude: float, rng: np.random.Generator, profile: MotionProfile = MOTIONS["calm"]) -> Trajectory:
    """Static UAV (calm: 0.5-1 m drift, +-0.3 m altitude, yaw wobble below 0.5 deg), attitude jitter."""
    t = _grid(seconds)
    yaw0 = rng.uniform(-math.pi, math.pi)
    x = wander(rng, t, rng.uniform(*profile.hover_drift_m), 0.03, 0.25)
    y = wander(rng, t, rng.uniform(*profile.hover_drift_m), 0.03, 0.25)
    z = altitude + wander(rng, t, min(profile.hover_climb[0], profile.hover_climb[1] * altitude), 0.05, 0.3)
    yaw = yaw0 + wander(rng, t, math.radians(rng.uniform(*profile.wobble_deg)), 0.05, 0.5)
    pitch, roll = _jitter(rng, t, profile)
    return Trajectory(t, x, y, z, yaw, pitch, roll)


def yaw_rate_profile(rng: np.random.Generator, t: F64, lo_deg: float = 10.0, hi_deg: float = 40.0) -> F64:
    """Yaw rate (rad/s): segments of 2-5 s at 10-40 deg/s, reversing now and then, blended smoothly.

    The rate starts at 0 (a UAV at rest), reverses at least once (by the middle of the flight at
    the latest) and each change takes 0.8 s (a raised-cosine ramp).
    """
    knots, rates = [float(t[0])], [0.0]
    sign = float(rng.choice([-1.0, 1.0]))
    reversed_once = False
    while knots[-1] < t[-1]:
        knots.append(knots[-1] + (0.5 if len(knots) == 1 else rng.uniform(2.0, 5.0)))
        late = knots[-1] > 0.5 * (t[0] + t[-1]) and not reversed_once  # at least one reversal per flight
        if len(rates) > 1 and (rng.random() < 0.3 or late):
            sign, reversed_once = -sign, True
        rates.append(sign * math.radians(rng.uniform(lo_deg, hi_deg)))
    rate = np.full_like(t, rates[0])
    ramp = 0.8
    for start, before, after in zip(knots[1:], rates[:-1], rates[1:]):
        s = np.clip((t - start) / ramp, 0.0, 1.0)
        rate += (after - before) * 0.5 * (1.0 - np.cos(math.pi * s))
    return rate


def turn(seconds: float, altitude: float, rng: np.random.Generator, profile: MotionProfile = MOTIONS["calm"]) -> Trajectory:
    """Rotating UAV: varying yaw rate with reversals, drift, altitude change and jitter (calm: 1.5-3 m, +-10 %)."""
    t = _grid(seconds)
    rate = yaw_rate_profile(rng, t, *profile.yaw_rate_deg)
    steps = np.diff(t) * 0.5 * (rate[1:] + rate[:-1])
    yaw = rng.uniform(-math.pi, math.pi) + np.concatenate([[0.0], np.cumsum(steps)])
    x = wander(rng, t, rng.uniform(*profile.drift_m), 0.02, 0.15)
    y = wander(rng, t, rng.uniform(*profile.drift_m), 0.02, 0.15)
    z = altitude * (1.0 + wander(rng, t, profile.climb, 0.03, 0.1, terms=2))
    pitch, roll = _jitter(rng, t, profile)
    return Trajectory(t, x, y, z, yaw, pitch, roll)
