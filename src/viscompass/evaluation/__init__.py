"""Evaluation: the seed paper's protocol and report, metrics, track metrics, benchmarks and debug images.

:func:`evaluate` runs the absolute compass's evaluation (Baumann et al., section 4) over a map set
and a test set and writes the report; :func:`track_metrics` scores a relative track against
ground truth; :func:`bench_detector` measures a detector's frame rate against the seed's loop.
"""

from .benchmark import bench_detector
from .metrics import Scores, expected_calibration_error, heading_errors_deg, roc_auc, score
from .protocol import EvalOptions, evaluate
from .report import summary_table
from .track_metrics import TrackMetrics, compare, track_metrics

__all__ = [
    "EvalOptions",
    "Scores",
    "TrackMetrics",
    "bench_detector",
    "compare",
    "evaluate",
    "expected_calibration_error",
    "heading_errors_deg",
    "roc_auc",
    "score",
    "summary_table",
    "track_metrics",
]
