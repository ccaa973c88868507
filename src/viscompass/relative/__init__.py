"""The relative visual compass for a downward-looking camera (Liu et al., Remote Sensing 2022).

Yaw relative to the first frame, unwrapped, tracked against keyframes from clustered keypoints
and line segments (``pl``, the paper's method) or from the baselines ``affine`` and ``phase``;
frames too far apart for the flow (survey photographs) are matched by descriptors (``sparse``).
Feed frames to a :class:`RelativeTracker`; each update is a :class:`YawEstimate`.
"""

from .debug_video import DebugVideo
from .similarity import Similarity
from .sparse import SparseFallback, SparseMethod, SparseSettings
from .tracker import METHODS, SPARSE_MODES, KeyframeRule, RelativeTracker, TrackerSettings, YawEstimate, create_method

__all__ = [
    "METHODS",
    "DebugVideo",
    "KeyframeRule",
    "RelativeTracker",
    "SPARSE_MODES",
    "Similarity",
    "SparseFallback",
    "SparseMethod",
    "SparseSettings",
    "TrackerSettings",
    "YawEstimate",
    "create_method",
]
