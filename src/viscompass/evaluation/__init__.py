"""Evaluation: the seed paper's protocol and report, metrics, track metrics, benchmarks and debug images.

:func:`evaluate` runs the absolute compass's evaluation (Baumann et al., section 4) over a map set
and a test set and writes the report (:func:`evaluate_folders`: over two dataset folders, cameras
chosen as ``viscompass eval`` does); :func:`track_metrics` scores a relative track against
ground truth; :func:`bench_detector` measures a detector's frame rate against the seed's loop;
:func:`predict_inputs` predicts images and dataset folders; :func:`run_demo` renders the hall and
evaluates on it.
"""

from .benchmark import bench_detector, run_bench
from .demo import DemoRun, run_demo
from .metrics import Scores, expected_calibration_error, heading_errors_deg, roc_auc, score
from .predict_run import PredictRun, predict_inputs
from .protocol import EvalOptions, EvalRun, evaluate, evaluate_folders
from .report import summary_table
from .track_metrics import TrackMetrics, compare, track_metrics

__all__ = [
    "DemoRun",
    "EvalOptions",
    "EvalRun",
    "PredictRun",
    "Scores",
    "TrackMetrics",
    "bench_detector",
    "compare",
    "evaluate",
    "evaluate_folders",
    "expected_calibration_error",
    "heading_errors_deg",
    "predict_inputs",
    "roc_auc",
    "run_bench",
    "run_demo",
    "score",
    "summary_table",
    "track_metrics",
]
