"""The heading filter fed frame by frame (``bag run --fuse``): gyro samples and compass readings as they come."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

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

    def gyro_samples(self, times: ArrayLike, rates: ArrayLike) -> None:
        """Many z rates at once (``times`` increasing, s; ``rates`` rad/s), e.g. the IMU samples
        buffered since the last frame: :meth:`HeadingFilter.gyro_samples`, one call.

        Samples older than the filter's time are dropped and counted in ``late``, and so are
        non-finite ones (as :meth:`gyro` skips them).
        """
        t = np.asarray(times, dtype=np.float64).reshape(-1).tolist()
        r = np.asarray(rates, dtype=np.float64).reshape(-1).tolist()
        if len(t) != len(r):
            raise ValueError(f"{len(t)} gyro times but {len(r)} rates")
        pairs = [(a, b) for a, b in zip(t, r) if math.isfinite(a) and math.isfinite(b)]
        if self.filter is None and pairs:
            self.filter = HeadingFilter(self.settings, t0=pairs[0][0])
        if self.filter is None:
            return
        floor = self.filter.time - 1e-9
        fresh = [p for p in pairs if p[0] >= floor]
        self.late += len(pairs) - len(fresh)
        if any(b[0] < a[0] for a, b in zip(fresh, fresh[1:])):  # arrival order that is not time order: sort, as a stream would be
            fresh.sort(key=lambda p: p[0])  # stable
        self.filter.gyro_samples([p[0] for p in fresh], [p[1] for p in fresh])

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
