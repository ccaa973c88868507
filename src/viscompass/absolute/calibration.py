"""Calibrated confidence: raw compass confidence -> probability that the heading is right.

The compass's raw confidence orders answers well (high ROC AUC) but its value is not a
probability. A localisation filter needs ``P(|error| <= window)``, so an evaluation fits the
mapping with isotonic regression (monotone, no shape assumed; Zadrozny & Elkan, KDD 2002) and
stores it in the map as a piecewise-linear curve. Applying it needs only ``numpy.interp``, so
the robot does not need scikit-learn.

The curve passes through ``(0, 0)``: a raw confidence of 0 is no evidence, and no calibration
turns it into some. Fitted on views of the mapped scene only, an isotonic curve's lowest knot
is the accuracy of the worst in-map views and would lift every raw confidence near 0 to it;
the evaluation therefore adds views of other scenes as negatives (correct = false), weighted
by ``weights`` (``viscompass.evaluation`` gives them, together, the weight of the in-map views:
a prior of one half that a view shows a scene the map does not hold).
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


def fit_calibration(
    confidence: ArrayLike,
    correct: ArrayLike,
    window_deg: float,
    weights: ArrayLike | None = None,
    *,
    min_step_share: float = 0.0,
) -> ConfidenceCalibration:
    """Isotonic regression of ``correct`` on raw ``confidence``, through ``(0, 0)``.

    Parameters
    ----------
    confidence : array_like of float
        Raw confidences in ``[0, 1]``, shape (N,).
    correct : array_like of bool
        Whether each answer lay within ``window_deg`` of the truth, shape (N,).
    window_deg : float
        The window (degrees) ``correct`` was judged with.
    weights : array_like of float, optional
        Non-negative sample weights, shape (N,) (default: all 1).
    min_step_share : float, optional
        Least share of the total weight a step of the curve must rest on: a step of the
        isotonic fit holding less is pooled with the step below it (its value is the pooled
        accuracy, lower). Two or three views just above the other scenes' raw confidences, one
        of them right, otherwise make a step of 0.5 that lifts every other scene landing there.

    Returns
    -------
    ConfidenceCalibration
        Knots from 0 (value 0: no evidence stays no evidence) to 1 (the last fitted value); a
        step function (each fitted value holds up to the next knot), so a raw confidence above
        every negative seen is not lifted part of the way to the next, higher value.

    Raises
    ------
    ValueError
        With fewer than two distinct confidence values.

    Examples
    --------
    >>> cal = fit_calibration([0.2, 0.4, 0.6, 0.8], [False, True, True, True], 45.0)
    >>> cal([0.0, 0.2, 0.39, 0.9]).round(3).tolist()
    [0.0, 0.0, 0.0, 1.0]
    """
    from sklearn.isotonic import IsotonicRegression

    x = np.asarray(confidence, dtype=np.float64)
    y = np.asarray(correct, dtype=np.float64)
    if x.size < 2 or np.unique(x).size < 2:
        raise ValueError("calibration needs at least two distinct confidence values")
    w = None if weights is None else np.asarray(weights, dtype=np.float64)
    model = IsotonicRegression(y_min=0.0, y_max=1.0, increasing=True, out_of_bounds="clip").fit(x, y, sample_weight=w)
    knots_x = np.asarray(model.X_thresholds_, dtype=np.float64)
    knots_y = np.asarray(model.y_thresholds_, dtype=np.float64)
    if min_step_share > 0.0:
        knots_x, knots_y = _pooled_steps(model, x, np.ones_like(x) if w is None else w, min_step_share)
    if knots_x[0] > 0.0:
        knots_x, knots_y = np.r_[0.0, knots_x], np.r_[0.0, knots_y]
    else:
        knots_y = np.r_[0.0, knots_y[1:]]
    if knots_x[-1] < 1.0:
        knots_x, knots_y = np.r_[knots_x, 1.0], np.r_[knots_y, knots_y[-1]]
    knots_x, knots_y = _steps(knots_x, knots_y)
    return ConfidenceCalibration(tuple(knots_x), tuple(np.clip(knots_y, 0, 1)), float(window_deg), int(x.size))


def _pooled_steps(
    model: Any, x: NDArray[np.float64], w: NDArray[np.float64], share: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The isotonic fit's steps (runs of one fitted value over the sorted samples) with every
    step lighter than ``share`` of the total weight pooled into the one below it (the lowest
    into the one above); pooling neighbours of a monotone fit keeps it monotone."""
    order = np.argsort(x, kind="stable")
    xs, ws = x[order], w[order]
    fitted = np.asarray(model.predict(xs), dtype=np.float64)
    starts = np.flatnonzero(np.r_[True, np.diff(fitted) != 0])
    ends = np.r_[starts[1:], xs.size]
    steps = [
        [float(xs[a]), float(xs[b - 1]), float(ws[a:b].sum()), float((ws[a:b] * fitted[a:b]).sum())] for a, b in zip(starts, ends)
    ]
    least = share * float(ws.sum())
    i = 0
    while len(steps) > 1 and i < len(steps):
        if steps[i][2] >= least:
            i += 1
            continue
        j = i - 1 if i > 0 else 1  # pool with the step below (the lowest: with the one above)
        lo, hi = min(i, j), max(i, j)
        steps[lo] = [steps[lo][0], steps[hi][1], steps[lo][2] + steps[hi][2], steps[lo][3] + steps[hi][3]]
        del steps[hi]
        i = lo
    kx = np.array([v for step in steps for v in (step[0], step[1])])
    ky = np.array([step[3] / step[2] if step[2] > 0 else 0.0 for step in steps for _ in (0, 1)])
    keep = np.r_[True, np.diff(kx) > 0]  # a one-sample step has equal ends
    return kx[keep], ky[keep]


def _steps(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The isotonic fit as the step function it is: between two fitted values the lower holds
    up to the next knot (a knot just before it keeps it), instead of a linear ramp that lifts
    a raw confidence just above every negative seen towards the in-map views' accuracy."""
    rise = np.flatnonzero(np.diff(y) > 0) + 1  # knots where the value goes up
    rise = rise[x[rise] - x[rise - 1] > 2e-9]
    if rise.size == 0:
        return x, y
    return np.insert(x, rise, x[rise] - 1e-9), np.insert(y, rise, y[rise - 1])


def cross_validated_confidence(
    confidence: ArrayLike,
    correct: ArrayLike,
    groups: ArrayLike,
    window_deg: float,
    folds: int = 5,
    weights: ArrayLike | None = None,
    *,
    min_step_share: float = 0.0,
) -> NDArray[np.float64]:
    """Out-of-fold calibrated confidences: each group (e.g. a field position, or one other
    scene) is calibrated by a curve fitted without it, so the reported "after" figures are not
    fitted to themselves. ``weights`` are :func:`fit_calibration`'s.
    """
    x = np.asarray(confidence, dtype=np.float64)
    y = np.asarray(correct, dtype=bool)
    w = np.ones_like(x) if weights is None else np.asarray(weights, dtype=np.float64)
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
        out[test] = fit_calibration(x[train], y[train], window_deg, w[train], min_step_share=min_step_share)(x[test])
    return out
