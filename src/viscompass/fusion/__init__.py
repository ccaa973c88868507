"""One heading over time: a Bayes filter on the circle for compass fixes, relative yaw and gyro.

:class:`HeadingFilter` is the filter; :class:`OnlineFusion` feeds it from a live or recorded stream
(out-of-order samples dropped); :func:`run_fusion` runs it over whole recorded streams.
"""

from .heading_filter import FilterSettings, HeadingBelief, HeadingFilter
from .likelihood import fix_likelihood, wrapped_normal
from .online import OnlineFusion
from .streams import Fix, RateSample, YawSample, output_grid, run_fusion

__all__ = [
    "FilterSettings",
    "Fix",
    "HeadingBelief",
    "HeadingFilter",
    "OnlineFusion",
    "RateSample",
    "YawSample",
    "fix_likelihood",
    "output_grid",
    "run_fusion",
    "wrapped_normal",
]
