"""``viscompass fuse``: the heading filter over CSV files of compass fixes, relative yaw and a gyro.

:func:`fuse_files` checks the noise settings and the inputs (fixes with a heading; the other
streams on the fixes' clock), runs the filter at every fix or on a grid at ``rate`` Hz and returns
the beliefs with the input counts (:func:`~viscompass.io.fusion_csv.save_fused` writes them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import ViscompassError
from ..fusion.heading_filter import FilterSettings, HeadingBelief
from ..fusion.streams import output_grid, run_fusion
from .fusion_csv import read_fixes, read_gyro, read_relative

#: At most this many output rows on a ``rate`` grid.
MAX_GRID_ROWS = 10_000_000


@dataclass
class FusionRun:
    """The fused beliefs and how many samples of each input went in."""

    beliefs: list[HeadingBelief]
    fixes: int
    relative: int
    gyro: int


def fuse_files(
    absolute: Path,
    *,
    relative: Path | None = None,
    gyro: Path | None = None,
    falls: Sequence[float] = (),
    rate: float | None = None,
    gyro_noise: float = 0.02,
    gyro_bias_walk: float = 0.002,
    relative_drift: float = 0.05,
    relative_scale: float = 0.005,
    kidnap_rate: float = 0.1,
) -> FusionRun:
    """Fuse the fixes of ``absolute`` with ``relative`` yaw and ``gyro`` rates; ``falls`` are
    times after which the heading is unknown. Noise: ``gyro_noise`` (deg/s/sqrt(Hz)),
    ``gyro_bias_walk`` (deg/s/sqrt(s)), ``relative_drift`` (deg/sqrt(s)), ``relative_scale``
    (fraction), ``kidnap_rate`` (unsignalled jumps per minute). Output at every fix, or at ``rate`` Hz."""
    noise = {
        "gyro_noise": gyro_noise,
        "gyro_bias_walk": gyro_bias_walk,
        "relative_drift": relative_drift,
        "relative_scale": relative_scale,
        "kidnap_rate": kidnap_rate,
    }
    for name, value in noise.items():
        if not (math.isfinite(value) and value >= 0):
            raise ViscompassError(f"--{name.replace('_', '-')} {value} must be a non-negative number")
    if rate is not None and not (math.isfinite(rate) and rate > 0):
        raise ViscompassError(f"--rate {rate} must be a positive frequency in Hz")

    fixes = read_fixes(absolute)
    if not fixes:
        raise ViscompassError(f"{absolute} has no fix with a heading; nothing to fuse")
    relative_samples = read_relative(relative) if relative else []
    gyro_samples = read_gyro(gyro) if gyro else []
    first, last = fixes[0].t, fixes[-1].t
    for name, stream in (("relative", relative_samples), ("gyro", gyro_samples)):
        if stream and (stream[-1].t < first or stream[0].t > last):
            raise ViscompassError(
                f"the {name} times ({stream[0].t:g}..{stream[-1].t:g} s) do not overlap the fixes' ({first:g}..{last:g} s); "
                "give all files on one clock"
            )
    settings = FilterSettings(
        gyro_noise_density=math.radians(gyro_noise),
        bias_walk=math.radians(gyro_bias_walk),
        relative_drift=math.radians(relative_drift),
        relative_scale_error=relative_scale,
        kidnap_rate=kidnap_rate / 60.0,
    )
    times = None
    if rate is not None:
        stamps = [f.t for f in fixes] + [r.t for r in relative_samples] + [g.t for g in gyro_samples]
        if (max(stamps) - min(stamps)) * rate > MAX_GRID_ROWS:
            raise ViscompassError(f"--rate {rate} over {max(stamps) - min(stamps):g} s is more than 10 million rows; lower it")
        times = output_grid(min(stamps), max(stamps), rate)
    beliefs = run_fusion(fixes, relative_samples, gyro_samples, falls, output_times=times, settings=settings)
    return FusionRun(beliefs, len(fixes), len(relative_samples), len(gyro_samples))
