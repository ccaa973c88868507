"""The heading filter fed frame by frame (``bag run --fuse``): gyro samples and compass readings as they come."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .heading_filter import FilterSettings, HeadingBelief, HeadingFilter


class OnlineFusion:
    """Feeds a :class:`HeadingFilter` from a stream in time order; out-of-order samples are dropped and counted."""

    def __init__(self, settings: FilterSettings = FilterSettings()) -> None:
        self.settings = settings
        self.filter: HeadingFilter | None = None
        self.late = 0  # samples older than the filter's time, skipped

    def _ready(self, t: float) -> HeadingFilter | None:
        if self.filter is None:
            self.filter = HeadingFilter(self.settings, t0=t)
        elif t < self.filter.time - 1e-9:
            self.late += 1
            return None
        return self.filter

    def gyro(self, t: float, rate: float) -> None:
        """A z rate (rad/s, counter-clockwise) at ``t`` (s)."""
        f = self._ready(t)
        if f is not None and math.isfinite(rate):
            f.gyro(t, rate)

    def gyro_samples(self, times: NDArray[np.floating], rates: NDArray[np.floating]) -> None:
        """Many z rates at once (``times`` increasing, s; ``rates`` rad/s), e.g. the IMU samples
        buffered since the last frame: :meth:`HeadingFilter.gyro_samples`, one array step.

        Samples older than the filter's time are dropped and counted in ``late``, and so are
        non-finite ones (as :meth:`gyro` skips them).
        """
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        r = np.asarray(rates, dtype=np.float64).reshape(-1)
        keep = np.isfinite(t) & np.isfinite(r)
        if self.filter is None and np.any(keep):
            self.filter = HeadingFilter(self.settings, t0=float(t[keep][0]))
        if self.filter is None:
            return
        fresh = keep & (t >= self.filter.time - 1e-9)
        self.late += int(np.sum(keep & ~fresh))
        t, r = t[fresh], r[fresh]
        if t.size > 1 and np.any(np.diff(t) < 0):  # arrival order that is not time order: sort, as a stream would be
            order = np.argsort(t, kind="stable")
            t, r = t[order], r[order]
        self.filter.gyro_samples(t, r)

    def rotate(self, angle: float) -> None:
        """Turn the belief by ``angle`` (rad): the second half's 180 degrees."""
        if self.filter is not None:
            self.filter.rotate(angle)

    def fall(self, t: float) -> None:
        f = self._ready(t)
        if f is not None:
            f.kidnap(t)

    def fix(self, t: float, heading: float | None, confidence: float, std: float | None) -> HeadingBelief | None:
        """Fuse one compass answer (``heading`` ``None``: no answer) and return the belief at ``t``."""
        f = self._ready(t)
        if f is None:
            return None
        if heading is not None and math.isfinite(heading) and math.isfinite(confidence):
            f.fix(t, heading, confidence, std if std is not None and math.isfinite(std) else None)
        return f.belief(t)
