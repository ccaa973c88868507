"""The seed paper's figures (section 4) as PNG files: ROC curves (Fig. 3), confusion matrices
(Fig. 4), the arrow field over the pitch (Fig. 5), processing rates (Fig. 6), plus error vs
confidence and reliability diagrams for the calibration."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..atomic import atomic_writer
from .metrics import expected_calibration_error, heading_errors_deg, reliability_bins, roc_curve
from .runner import Record, Run, correct_mask

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .track_metrics import TrackComparison


def _pyplot() -> Any:  # matplotlib.pyplot, imported on first use
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Figure, path: Path) -> Path:

    with atomic_writer(path, "wb") as handle:
        fig.savefig(handle, format="png", dpi=110, bbox_inches="tight")
    _pyplot().close(fig)
    return path


def _errors(records: Sequence[Record]) -> np.ndarray:
    pred = np.array([math.nan if r.heading_deg is None else r.heading_deg for r in records])
    return heading_errors_deg(pred, np.array([r.truth_deg for r in records]))


def plot_roc(runs: Sequence[Run], window_deg: float, path: Path) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 4.6))
    for run in runs:
        correct = correct_mask(run.records, window_deg)
        fpr, tpr, _ = roc_curve([r.confidence for r in run.records], correct)
        if fpr.size:
            style = "-" if run.estimator == "default" else "--"
            auc = run.scores.roc_auc if run.scores else float("nan")
            ax.plot(fpr, tpr, style, label=f"{run.detector} / {run.estimator} (AUC {auc:.3f})")
    ax.plot([0, 1], [0, 1], "--", color="0.6", lw=0.8, label="chance")
    ax.set(xlabel="false positive rate", ylabel="true positive rate", xlim=(0, 1), ylim=(0, 1.01))
    ax.set_title(f"ROC: confidence vs heading within ±{window_deg:g}°")
    if len(ax.get_legend_handles_labels()[0]) > 1:
        ax.legend(loc="lower right", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no ROC: every answer is correct (or every one wrong)", ha="center", fontsize=8)
    return _save(fig, path)


def plot_confusion(runs: Sequence[Run], threshold: float, path: Path) -> Path:
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(runs), figsize=(3.3 * len(runs), 3.1), squeeze=False, layout="constrained")
    for ax, run in zip(axes[0], runs):
        s = run.scores
        assert s is not None
        matrix = np.array([[s.tp, s.fn], [s.fp, s.tn]])
        ax.imshow(matrix, cmap="Blues", vmin=0, vmax=max(1, s.n))
        for (i, j), label in zip([(0, 0), (0, 1), (1, 0), (1, 1)], ["TP", "FN", "FP", "TN"]):
            v = matrix[i, j]
            ax.text(
                j,
                i,
                f"{label}\n{v}\n{v / max(1, s.n):.1%}",
                ha="center",
                va="center",
                fontsize=9,
                color="black" if v < 0.6 * s.n else "white",
            )
        ax.set_xticks([0, 1], [f"confidence\n≥ {threshold:g}", f"confidence\n< {threshold:g}"], fontsize=8)
        ax.set_yticks([0, 1], ["correct", "wrong"], fontsize=8, rotation=90, va="center")
        ax.set_title(f"{run.detector} / {run.estimator}", fontsize=9)
    return _save(fig, path)


def plot_arrow_field(
    run: Run, heading_deg: float, window_deg: float, path: Path, field_size: tuple[float, float] | None = None
) -> Path | None:
    """One arrow per test position, for the test heading nearest ``heading_deg`` there (Fig. 5):
    direction = prediction, length = confidence, colour = error."""
    by_pos: dict[tuple[float, float], Record] = {}
    for r in run.records:
        if r.x is None or r.y is None:
            continue
        key = (r.x, r.y)
        gap = abs((r.truth_deg - heading_deg + 180.0) % 360.0 - 180.0)
        best = by_pos.get(key)
        if best is None or gap < abs((best.truth_deg - heading_deg + 180.0) % 360.0 - 180.0):
            by_pos[key] = r
    if not by_pos:
        return None
    plt = _pyplot()
    records = list(by_pos.values())
    xs = np.array([r.x for r in records], dtype=float)
    ys = np.array([r.y for r in records], dtype=float)
    err = _errors(records)
    spacing = _grid_spacing(xs, ys)
    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    if field_size is not None:
        length, width = field_size
        ax.add_patch(plt.Rectangle((-length / 2, -width / 2), length, width, fill=False, color="green", lw=1.2))
        ax.plot([0, 0], [-width / 2, width / 2], color="green", lw=0.8)
        for side in (-1, 1):  # goals: black bars as in the paper's figure
            ax.plot([side * length / 2] * 2, [-1.3, 1.3], color="black", lw=5)
    cmap = plt.get_cmap("RdYlGn_r")
    for r, x, y, e in zip(records, xs, ys, err):
        if r.heading_deg is None:
            ax.plot(x, y, "x", color="0.4", ms=7)
            continue
        length = 0.9 * spacing * max(r.confidence, 0.05)
        dx, dy = length * math.cos(math.radians(r.heading_deg)), length * math.sin(math.radians(r.heading_deg))
        colour = cmap(min(e, 90.0) / 90.0)
        ax.annotate("", (x + dx, y + dy), (x, y), arrowprops=dict(arrowstyle="-|>", color=colour, lw=1.6))
        if r.confidence >= 0.5 and e > window_deg:  # a false positive, circled as in the paper
            ax.add_patch(plt.Circle((x, y), 0.25 * spacing, fill=False, color="red", lw=1.2))
    marks = [
        plt.Line2D([], [], marker="$\u2192$", ls="", color="0.3", ms=10, label="answer (length = confidence)"),
        plt.Line2D([], [], marker="o", ls="", mfc="none", color="red", ms=9, label="confident but wrong (false positive)"),
        plt.Line2D([], [], marker="x", ls="", color="0.4", ms=7, label="no answer"),
    ]
    if field_size is not None:
        marks.append(plt.Line2D([], [], color="black", lw=5, label="goal"))
    ax.legend(handles=marks, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=8, frameon=False)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, 90))
    fig.colorbar(sm, ax=ax, label="heading error (°), clipped at 90")
    ax.set_aspect("equal")
    ax.set(xlabel="x (m), towards the opponent goal", ylabel="y (m)")
    ax.set_title(f"{run.detector} / {run.estimator}: test views facing about {heading_deg:g}°", fontsize=9)
    return _save(fig, path)


def _grid_spacing(xs: np.ndarray, ys: np.ndarray) -> float:
    pts = np.column_stack([xs, ys])
    if len(pts) < 2:
        return 1.0
    d = np.sqrt(((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1))
    d[d == 0] = np.inf
    return float(np.median(d.min(axis=1)))


def plot_error_vs_confidence(runs: Sequence[Run], window_deg: float, path: Path) -> Path:
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(runs), figsize=(3.4 * len(runs), 3.2), squeeze=False, sharey=True, layout="constrained")
    for ax, run in zip(axes[0], runs):
        err = _errors(run.records)
        conf = np.array([r.confidence for r in run.records])
        ax.scatter(conf, np.maximum(err, 1e-2), s=6, alpha=0.5)
        ax.axhline(window_deg, color="red", lw=0.8, ls="--", label=f"±{window_deg:g}°: correct below")
        ax.set_yscale("log")
        ax.set(xlabel="confidence", xlim=(-0.02, 1.02), title=f"{run.detector} / {run.estimator}")
    axes[0][0].set_ylabel("heading error (°)")
    axes[0][0].legend(loc="upper right", fontsize=8)
    return _save(fig, path)


def plot_reliability(runs: Sequence[Run], window_deg: float, path: Path) -> Path:
    """Observed share correct vs confidence, raw and (where fitted) calibrated out-of-fold,
    in bins of equal count; the legend gives the expected calibration error."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(runs), figsize=(3.6 * len(runs), 3.4), squeeze=False, sharey=True, layout="constrained")
    for ax, run in zip(axes[0], runs):
        correct = correct_mask(run.records, window_deg)
        curves = [("raw", [r.raw_confidence for r in run.records])]
        if run.calibration is not None:
            curves.append(("calibrated", [r.confidence for r in run.records]))
        for label, conf in curves:
            mean_conf, acc, count = reliability_bins(conf, correct, bins=8, equal_count=True)
            used = count > 0
            ece = expected_calibration_error(conf, correct)
            ax.plot(mean_conf[used], acc[used], "o-", ms=3, label=f"{label} (ECE {ece:.3f})")
        ax.plot([0, 1], [0, 1], "--", color="0.6", lw=0.8, label="perfect calibration")
        ax.set(xlabel="confidence", xlim=(0, 1), ylim=(0, 1.02), title=f"{run.detector} / {run.estimator}")
        ax.set_xticks([0, 0.25, 0.5, 0.75, 1], ["0", "0.25", "0.5", "0.75", "1"])
        ax.legend(fontsize=7, loc="upper left")
    axes[0][0].set_ylabel("share correct")
    return _save(fig, path)


def plot_rates(runs: Sequence[Run], path: Path) -> Path:
    """Per-frame time split and frames per second per detector (Fig. 6), default estimator."""
    plt = _pyplot()
    chosen = [r for r in runs if r.estimator == "default"] or list(runs)
    names = [f"{r.detector}" if r.estimator == "default" else r.name for r in chosen]
    parts = {k: np.array([r.timing_ms[k] for r in chosen]) for k in ("detect_ms", "match_ms", "estimate_ms")}
    fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(chosen), 3.4))
    bottom = np.zeros(len(chosen))
    for key, colour in zip(parts, ("#4c72b0", "#dd8452", "#55a868")):
        ax.bar(names, parts[key], bottom=bottom, color=colour, label=key.replace("_ms", ""))
        bottom += parts[key]
    for i, r in enumerate(chosen):
        ax.text(i, bottom[i], f"{r.timing_ms['fps']:.1f} Hz", ha="center", va="bottom", fontsize=9)
    ax.set(ylabel="ms per frame", title="processing rate")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_track(comparison: TrackComparison, path: Path, title: str = "") -> Path:
    """Yaw (predicted and true) and yaw error over time: a relative track against its ground truth."""
    plt = _pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    top.plot(comparison.t, comparison.truth, color="0.3", lw=2.0, label="truth")
    title = title or "yaw and yaw error over time"
    top.plot(comparison.t, comparison.predicted, color="tab:blue", lw=1.0, label="tracked")
    top.set_ylabel("yaw (deg)")
    top.legend(loc="best")
    top.grid(alpha=0.3)
    if title:
        top.set_title(title)
    bottom.plot(comparison.t, comparison.error, color="tab:red", lw=1.0)
    if comparison.confidence is not None and (comparison.confidence <= 0).any():
        lost = comparison.confidence <= 0
        bottom.plot(comparison.t[lost], comparison.error[lost], "x", color="0.2", ms=5, label="no increment (confidence 0)")
        bottom.legend(loc="best")
    bottom.axhline(0.0, color="0.5", lw=0.8)
    bottom.set_xlabel("time (s)")
    bottom.set_ylabel("error (deg)")
    bottom.grid(alpha=0.3)
    return _save(fig, path)
