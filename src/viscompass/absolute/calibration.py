"""Calibrated confidence: raw compass confidence -> probability that the heading is right.

The compass's raw confidence orders answers well (high ROC AUC) but its value is not a
probability. A localisation filter needs ``P(|error| <= window)``, so an evaluation fits the
mapping with isotonic regression (monotone, no shape assumed; Zadrozny & Elkan, KDD 2002) and
stores it in the map as a piecewise-linear curve. Applying it needs only ``numpy.interp``, so
the robot does not need scikit-learn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class ConfidenceCalibration:
    """Monotone piecewise-linear map from raw confidence to ``P(correct within window_deg)``."""

    raw: tuple[float, ...]
    calibrated: tuple[float, ...]
    window_deg: float
    n_samples: int
    method: str = "isotonic"

    def __post_init__(self) -> None:
        r = np.asarray(self.raw, dtype=np.float64)
        c = np.asarray(self.calibrated, dtype=np.float64)
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(c))):
            raise ValueError("calibration knots must be finite numbers")  # NaN fails every comparison below
        if not (math.isfinite(self.window_deg) and 0.0 < self.window_deg <= 360.0):
            raise ValueError(f"calibration window_deg={self.window_deg} must lie in (0, 360]")
        if self.n_samples < 0:
            raise ValueError(f"calibration n_samples={self.n_samples} must not be negative")
        if r.size < 2 or r.shape != c.shape or np.any(np.diff(r) < 0) or np.any(np.diff(c) < -1e-12):
            raise ValueError("a calibration needs >= 2 increasing knots with non-decreasing values")
        if c.min() < 0.0 or c.max() > 1.0:
            raise ValueError("calibrated values must lie in [0, 1]")

    def __call__(self, confidence: ArrayLike) -> NDArray[np.float64]:
        return np.interp(np.asarray(confidence, dtype=np.float64), self.raw, self.calibrated)

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "raw": list(self.raw),
            "calibrated": list(self.calibrated),
            "window_deg": self.window_deg,
            "n_samples": self.n_samples,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ConfidenceCalibration:
        """Inverse of :meth:`to_dict`; raises ``ValueError`` for missing, malformed,
        non-finite or non-monotonic content."""
        try:
            n_samples = float(data["n_samples"])
            if not n_samples.is_integer():
                raise ValueError(f"n_samples={data['n_samples']!r} is not a whole number")
            return cls(
                raw=tuple(float(v) for v in data["raw"]),
                calibrated=tuple(float(v) for v in data["calibrated"]),
                window_deg=float(data["window_deg"]),
                n_samples=int(n_samples),
                method=str(data.get("method", "isotonic")),
            )
        except (KeyError, TypeError, OverflowError) as exc:
            raise ValueError(f"malformed calibration ({exc!r})") from None


def fit_calibration(confidence: ArrayLike, correct: ArrayLike, window_deg: float) -> ConfidenceCalibration:
    """Isotonic regression of ``correct`` on raw ``confidence`` (knots at 0 and 1 added)."""
    from sklearn.isotonic import IsotonicRegression

    x = np.asarray(confidence, dtype=np.float64)
    y = np.asarray(correct, dtype=np.float64)
    if x.size < 2 or np.unique(x).size < 2:
        raise ValueError("calibration needs at least two distinct confidence values")
    model = IsotonicRegression(y_min=0.0, y_max=1.0, increasing=True, out_of_bounds="clip").fit(x, y)
    knots_x = np.asarray(model.X_thresholds_, dtype=np.float64)
    knots_y = np.asarray(model.y_thresholds_, dtype=np.float64)
    if knots_x[0] > 0.0:
        knots_x, knots_y = np.r_[0.0, knots_x], np.r_[knots_y[0], knots_y]
    if knots_x[-1] < 1.0:
        knots_x, knots_y = np.r_[knots_x, 1.0], np.r_[knots_y, knots_y[-1]]
    return ConfidenceCalibration(tuple(knots_x), tuple(np.clip(knots_y, 0, 1)), float(window_deg), int(x.size))


def cross_validated_confidence(
    confidence: ArrayLike, correct: ArrayLike, groups: ArrayLike, window_deg: float, folds: int = 5
) -> NDArray[np.float64]:
    """Out-of-fold calibrated confidences: each group (e.g. a field position) is calibrated
    by a curve fitted without it, so the reported "after" figures are not fitted to themselves.
    """
    x = np.asarray(confidence, dtype=np.float64)
    y = np.asarray(correct, dtype=bool)
    g = np.asarray(groups)
    unique = np.unique(g)
    rng = np.random.default_rng(0)
    fold_of_group = dict(zip(unique.tolist(), rng.permutation(unique.size) % max(1, min(folds, unique.size))))
    fold = np.array([fold_of_group[v] for v in g.tolist()])
    out = np.empty_like(x)
    for k in np.unique(fold):
        train, test = fold != k, fold == k
        if train.sum() < 2 or np.unique(x[train]).size < 2:
            out[test] = x[test]
            continue
        out[test] = fit_calibration(x[train], y[train], window_deg)(x[test])
    return out
