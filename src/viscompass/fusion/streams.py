"""Run the heading filter over timestamped streams: absolute fixes, relative yaw, gyro, falls.

Streams are merged in time order (at equal times: gyro, falls, relative, fixes). Relative yaw
comes as the relative compass writes it -- unwrapped yaw per frame -- and is turned into
increments between consecutive rows with a confidence; rows with confidence 0 carry no increment,
and the increment across such a gap gets ``gap_std``. Across a gap longer than the filter's
``relative_timeout`` no increment is taken (the tracker re-anchored there, losing the rotation
during the gap): the heading walks during the loss as with no motion input, and the fixes count
in full, so the filter follows them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from .heading_filter import FilterSettings, HeadingBelief, HeadingFilter


@dataclass(frozen=True)
class Fix:
    t: float
    heading: float  # rad
    confidence: float
    std: float | None = None  # rad


@dataclass(frozen=True)
class YawSample:
    t: float
    yaw: float  # rad, unwrapped
    confidence: float = 1.0


@dataclass(frozen=True)
class RateSample:
    t: float
    rate: float  # rad/s


_ORDER = {"gyro": 0, "fall": 1, "relative": 2, "fix": 3, "output": 4}
_Item = RateSample | YawSample | Fix | None  # None: a fall or an output time, told apart by the order


def run_fusion(
    fixes: Sequence[Fix] = (),
    relative: Sequence[YawSample] = (),
    gyro: Sequence[RateSample] = (),
    falls: Iterable[float] = (),
    *,
    output_times: Sequence[float] | None = None,
    settings: FilterSettings = FilterSettings(),
    relative_std: float | None = None,
    gap_std: float = math.radians(20.0),
) -> list[HeadingBelief]:
    """The belief at each of ``output_times`` (default: at every fix)."""
    events: list[tuple[float, int, _Item]] = []
    events += [(g.t, _ORDER["gyro"], g) for g in gyro]
    events += [(float(t), _ORDER["fall"], None) for t in falls]
    events += [(r.t, _ORDER["relative"], r) for r in relative]
    events += [(f.t, _ORDER["fix"], f) for f in fixes]
    times = [f.t for f in fixes] if output_times is None else list(output_times)
    events += [(float(t), _ORDER["output"], None) for t in times]
    if not events:
        return []
    events.sort(key=lambda e: (e[0], e[1]))
    filt = HeadingFilter(settings, t0=events[0][0])
    if relative:
        filt.reset_relative()  # relative yaw is the motion input from the start
    last_good: YawSample | None = None
    gap = False
    beliefs: list[HeadingBelief] = []
    for t, order, item in events:
        if isinstance(item, RateSample):
            filt.gyro(t, item.rate)
        elif isinstance(item, YawSample):
            if item.confidence <= 0:
                gap = True
                continue
            if last_good is None or t - last_good.t > settings.relative_timeout:
                # a first sample, or one after a long loss: the turn across the loss is unknown (the
                # tracker re-anchored); the heading walked meanwhile, the stream restarts here
                filt.propagate(t)
                filt.reset_relative(t)
            else:
                filt.relative(t, item.yaw - last_good.yaw, gap_std if gap else relative_std)
            last_good, gap = item, False
        elif isinstance(item, Fix):
            filt.fix(t, item.heading, item.confidence, item.std)
        elif order == _ORDER["fall"]:
            filt.kidnap(t)
        else:
            beliefs.append(filt.belief(t))
    return beliefs


def output_grid(start: float, stop: float, rate: float) -> list[float]:
    """Times from ``start`` to ``stop`` at ``rate`` Hz."""
    return list(np.arange(start, stop + 1e-9, 1.0 / rate))
