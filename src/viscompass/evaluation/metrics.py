"""Scores of heading predictions against ground truth (seed paper section 4.1).

A prediction is *correct* when its heading lies within ``window`` of the truth (45 degrees,
the paper's 90-degree window) and *positive* when its confidence reaches the threshold
(0.5 in the paper). Then (paper section 4, Fig. 4):

* TP: correct and confident; FP: wrong and confident (the costly case in a game);
* TN: wrong and not confident; FN: correct and not confident.

An image without an answer counts as wrong with confidence 0. Shares are of all images, as
the paper reports them (e.g. 639 TP and 9 FP of 1120 for SIFT).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray


def heading_errors_deg(predicted_deg: ArrayLike, truth_deg: ArrayLike) -> NDArray[np.float64]:
    """Absolute wrapped errors in degrees; ``nan`` predictions (no answer) give 180."""
    p = np.asarray(predicted_deg, dtype=np.float64)
    t = np.asarray(truth_deg, dtype=np.float64)
    err = np.abs((p - t + 180.0) % 360.0 - 180.0)
    return np.where(np.isnan(p), 180.0, err)


def facing_opponent_half(heading_deg: ArrayLike) -> NDArray[np.bool_]:
    """True where a heading is within 90 degrees of 0 (towards the opponent goal)."""
    h = np.asarray(heading_deg, dtype=np.float64)
    return np.abs((h + 180.0) % 360.0 - 180.0) < 90.0


def roc_curve(scores: ArrayLike, labels: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """False-positive rate, true-positive rate and thresholds (scikit-learn's ``roc_curve``).

    Returns empty arrays when the labels hold one class only (no curve exists).
    """
    from sklearn.metrics import roc_curve as _roc_curve

    y = np.asarray(labels, dtype=bool)
    if y.all() or not y.any():
        empty = np.zeros(0)
        return empty, empty, empty
    fpr, tpr, thresholds = _roc_curve(y, np.asarray(scores, dtype=np.float64), drop_intermediate=False)
    return fpr, tpr, thresholds


def roc_auc(scores: ArrayLike, labels: ArrayLike) -> float:
    """Area under the ROC curve; ``nan`` when the labels hold one class only."""
    from sklearn.metrics import roc_auc_score

    y = np.asarray(labels, dtype=bool)
    if y.all() or not y.any():
        return math.nan
    return float(roc_auc_score(y, np.asarray(scores, dtype=np.float64)))


@dataclass(frozen=True)
class Scores:
    """Scores of one detector/estimator pair on a test set."""

    n: int
    tp: int
    fp: int
    tn: int
    fn: int
    tp_share: float
    fp_share: float
    roc_auc: float
    answered: int
    median_error_deg: float
    p90_error_deg: float
    within_10: float
    within_45: float
    field_side_accuracy: float
    field_side_brier: float

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)


def score(
    predicted_deg: Sequence[float | None] | NDArray[np.float64],
    confidence: ArrayLike,
    truth_deg: ArrayLike,
    p_opponent_half: ArrayLike | None = None,
    threshold: float = 0.5,
    window_deg: float = 45.0,
) -> Scores:
    """Confusion counts, ROC AUC, error statistics and field-side accuracy.

    ``predicted_deg`` may hold ``None``/``nan`` for no answer. ``p_opponent_half`` defaults to
    1/0 from the predicted heading (0.5 without an answer).
    """
    pred = np.array([math.nan if v is None else float(v) for v in predicted_deg], dtype=np.float64)
    conf = np.asarray(confidence, dtype=np.float64)
    truth = np.asarray(truth_deg, dtype=np.float64)
    if not (pred.shape == conf.shape == truth.shape):
        raise ValueError("predictions, confidences and truths must have the same length")
    n = int(pred.size)
    err = heading_errors_deg(pred, truth)
    correct = err <= window_deg
    positive = conf >= threshold
    tp = int(np.sum(correct & positive))
    fp = int(np.sum(~correct & positive))
    tn = int(np.sum(~correct & ~positive))
    fn = int(np.sum(correct & ~positive))
    if p_opponent_half is None:
        p_side = np.where(np.isnan(pred), 0.5, facing_opponent_half(np.nan_to_num(pred)).astype(float))
    else:
        p_side = np.asarray(p_opponent_half, dtype=np.float64)
    true_side = facing_opponent_half(truth)
    decided = p_side != 0.5
    side_correct = (p_side > 0.5) == true_side
    side_acc = float(np.mean(np.where(decided, side_correct, 0.5))) if n else math.nan
    brier = float(np.mean((p_side - true_side.astype(float)) ** 2)) if n else math.nan
    return Scores(
        n=n,
        tp=tp,
        fp=fp,
        tn=tn,
        fn=fn,
        tp_share=tp / n if n else math.nan,
        fp_share=fp / n if n else math.nan,
        roc_auc=roc_auc(conf, correct),
        answered=int(np.sum(~np.isnan(pred))),
        median_error_deg=float(np.median(err)) if n else math.nan,
        p90_error_deg=float(np.percentile(err, 90)) if n else math.nan,
        within_10=float(np.mean(err <= 10.0)) if n else math.nan,
        within_45=float(np.mean(err <= 45.0)) if n else math.nan,
        field_side_accuracy=side_acc,
        field_side_brier=brier,
    )


def reliability_bins(
    confidence: ArrayLike, correct: ArrayLike, bins: int = 10, equal_count: bool = False
) -> tuple[NDArray, NDArray, NDArray]:
    """Mean confidence, observed accuracy and count per confidence bin.

    Bins are of equal width, or with ``equal_count`` of (about) equal size: confidences pile up
    near 1, and equal-width bins near 0.5 then hold a handful of images and mostly show noise.
    """
    c = np.asarray(confidence, dtype=np.float64)
    y = np.asarray(correct, dtype=np.float64)
    if equal_count and c.size:
        order = np.argsort(c, kind="stable")
        idx = np.empty(c.size, dtype=int)
        idx[order] = np.minimum(np.arange(c.size) * bins // c.size, bins - 1)
    else:
        idx = np.clip((c * bins).astype(int), 0, bins - 1)
    count = np.bincount(idx, minlength=bins).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_conf = np.bincount(idx, weights=c, minlength=bins) / count
        accuracy = np.bincount(idx, weights=y, minlength=bins) / count
    return mean_conf, accuracy, count


def expected_calibration_error(confidence: ArrayLike, correct: ArrayLike, bins: int = 10) -> float:
    """Count-weighted mean |accuracy - confidence| over the reliability bins."""
    mean_conf, accuracy, count = reliability_bins(confidence, correct, bins)
    used = count > 0
    if not used.any():
        return math.nan
    return float(np.sum(count[used] * np.abs(accuracy[used] - mean_conf[used])) / count[used].sum())


def operating_points(
    correct: ArrayLike, confidence: ArrayLike, thresholds: Sequence[float] = (0.5, 0.7, 0.8, 0.9, 0.95)
) -> list[dict[str, float]]:
    """TP and FP shares (of all images) at several confidence thresholds, to pick one."""
    ok = np.asarray(correct, dtype=bool)
    conf = np.asarray(confidence, dtype=np.float64)
    n = max(1, ok.size)
    return [
        {"threshold": float(t), "tp_share": float(np.sum(ok & (conf >= t)) / n), "fp_share": float(np.sum(~ok & (conf >= t)) / n)}
        for t in thresholds
    ]
