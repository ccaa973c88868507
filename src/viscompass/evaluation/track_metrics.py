"""Accuracy of a relative yaw track against ground truth (``viscompass eval-track``).

The paper (Liu et al. 2022, Table) reports the mean and the spread of the yaw error per flight;
here also the mean absolute error (the issue's target), the RMS, the maximum, and the drift: the
slope of a straight line fitted to the error over time, in degrees per minute.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import DatasetError
from ..io.yaw_csv import YawSeries


@dataclass(frozen=True)
class TrackComparison:
    """Prediction and truth on their common frames: ``t`` (N,) s, ``predicted``/``truth``/``error`` (N,) degrees."""

    frame: NDArray[np.int64]
    t: NDArray[np.float64]
    predicted: NDArray[np.float64]
    truth: NDArray[np.float64]
    confidence: NDArray[np.float64] | None
    missing: int

    @property
    def error(self) -> NDArray[np.float64]:
        return self.predicted - self.truth


@dataclass(frozen=True)
class TrackMetrics:
    frames: int
    missing_frames: int
    duration_s: float
    mean_deg: float
    std_deg: float
    mean_abs_deg: float
    rms_deg: float
    max_abs_deg: float
    drift_deg_per_min: float
    lost_frames: int

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def compare(predicted: YawSeries, truth: YawSeries) -> TrackComparison:
    """Join on the frame index; both yaws are made relative to the first common frame."""
    common, pi, ti = np.intersect1d(predicted.frame, truth.frame, return_indices=True)
    if common.size < 2:
        raise DatasetError(
            "the prediction and the truth share fewer than 2 frame numbers; check that they belong to the same sequence"
        )
    pred = predicted.yaw_deg[pi]
    true = np.degrees(np.unwrap(np.radians(truth.yaw_deg)))[ti]  # tolerates a truth file wrapped into [0, 360)
    conf = predicted.confidence[pi] if predicted.confidence is not None else None
    return TrackComparison(common, truth.t[ti], pred - pred[0], true - true[0], conf, int(truth.frame.size - common.size))


def track_metrics(comparison: TrackComparison) -> TrackMetrics:
    err = comparison.error
    t = comparison.t
    duration = float(t[-1] - t[0])
    drift = float(np.polyfit(t - t[0], err, 1)[0] * 60.0) if duration > 0 else 0.0
    lost = int((comparison.confidence <= 0).sum()) if comparison.confidence is not None else 0
    return TrackMetrics(
        frames=int(err.size),
        missing_frames=comparison.missing,
        duration_s=duration,
        mean_deg=float(err.mean()),
        std_deg=float(err.std()),
        mean_abs_deg=float(np.abs(err).mean()),
        rms_deg=float(np.sqrt((err**2).mean())),
        max_abs_deg=float(np.abs(err).max()),
        drift_deg_per_min=drift,
        lost_frames=lost,
    )


def metrics_table(metrics: TrackMetrics) -> str:
    m = metrics
    return "\n".join(
        [
            f"frames          {m.frames} ({m.missing_frames} truth frames without a prediction, "
            f"{m.lost_frames} with confidence 0)",
            f"duration        {m.duration_s:.1f} s",
            f"mean error      {m.mean_deg:+.3f} deg   (std {m.std_deg:.3f})",
            f"mean |error|    {m.mean_abs_deg:.3f} deg",
            f"RMS error       {m.rms_deg:.3f} deg",
            f"max |error|     {m.max_abs_deg:.3f} deg",
            f"drift           {m.drift_deg_per_min:+.3f} deg/min",
        ]
    )
