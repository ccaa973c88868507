"""The relative visual compass for a downward-looking camera (Liu et al., Remote Sensing 2022).

Yaw relative to the first frame, unwrapped, tracked against keyframes from clustered keypoints
and line segments (``pl``, the paper's method) or from the baselines ``affine`` and ``phase``.
Feed frames to a :class:`RelativeTracker`; each update is a :class:`YawEstimate`.
"""

from .debug_video import DebugVideo
from .similarity import Similarity
from .tracker import METHODS, KeyframeRule, RelativeTracker, TrackerSettings, YawEstimate, create_method

__all__ = [
    "METHODS",
    "DebugVideo",
    "KeyframeRule",
    "RelativeTracker",
    "Similarity",
    "TrackerSettings",
    "YawEstimate",
    "create_method",
]
