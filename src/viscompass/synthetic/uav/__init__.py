"""Downward-looking UAV flights rendered by homography from a real nadir photograph (the relative compass's test data)."""

from .dataset import write_uav_sequence
from .flight import UavFlight, UavFrame, UavSequenceSpec, default_altitude, plan_uav_flight, render_uav_sequence

__all__ = [
    "UavFlight",
    "UavFrame",
    "UavSequenceSpec",
    "default_altitude",
    "plan_uav_flight",
    "render_uav_sequence",
    "write_uav_sequence",
]
