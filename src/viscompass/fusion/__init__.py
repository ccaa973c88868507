"""One heading over time: a Bayes filter on the circle for compass fixes, relative yaw and gyro."""

from .heading_filter import FilterSettings, HeadingBelief, HeadingFilter
from .likelihood import fix_likelihood, wrapped_normal

__all__ = ["FilterSettings", "HeadingBelief", "HeadingFilter", "fix_likelihood", "wrapped_normal"]
