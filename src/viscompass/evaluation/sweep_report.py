"""``report.html`` of a sweep: the results table and the trade-off plots tuners look at.

* accuracy (share within 45 degrees) against frames per second, one colour per detector;
* TP and FP shares against the ratio threshold, one line per other setting;
* median heading error against the feature count, one line per detector and estimator;
* for UAV cells, the mean absolute yaw error and the frame rate per method and sequence.

Plots are embedded as PNG (self-contained file); a plot whose axis does not vary in the sweep is left out.
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..atomic import write_bytes_atomic
from .plots import _pyplot

#: Columns of the table in the report (the CSV has them all).
TABLE_COLUMNS = (
    "cell", "source", "detector", "features", "estimator", "ratio", "horizon", "threshold", "calibrate", "method",
    "tp_share", "fp_share", "median_error_deg", "within_45", "mean_abs_deg", "fps", "cell_s", "status",
)  # fmt: skip


def _png(fig: Any) -> str:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100, bbox_inches="tight")
    _pyplot().close(fig)
    return base64.b64encode(buffer.getvalue()).decode()


def _ok(rows: Sequence[dict[str, Any]], kind: str) -> list[dict[str, Any]]:
    return [r for r in rows if r.get("kind") == kind and r.get("status") == "ok"]


def _groups(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        out.setdefault(", ".join(f"{k}={r.get(k)}" for k in keys), []).append(r)
    return out


def _num(value: Any) -> float:
    return float("nan") if value is None or value == "" else float(value)


def accuracy_vs_fps(rows: Sequence[dict[str, Any]]) -> Any | None:
    """Share within 45 degrees against frames per second, a colour per detector."""
    rows = _ok(rows, "eval")
    if not rows:
        return None
    fig, ax = _pyplot().subplots(figsize=(6, 4))
    for name, group in _groups(rows, ["detector"]).items():
        ax.scatter([_num(r["fps"]) for r in group], [_num(r["within_45"]) for r in group], label=name)
    ax.set(xlabel="frames per second", ylabel="share within 45°", title="Accuracy against speed")
    ax.legend(fontsize=8)
    return fig


def tp_fp_vs_ratio(rows: Sequence[dict[str, Any]]) -> Any | None:
    """TP and FP shares against the ratio threshold, a line per other setting."""
    rows = _ok(rows, "eval")
    if len({r["ratio"] for r in rows}) < 2:
        return None
    fig, (tp_ax, fp_ax) = _pyplot().subplots(1, 2, figsize=(10, 4))
    for name, group in _groups(rows, ["source", "detector", "features", "estimator", "threshold"]).items():
        group = sorted(group, key=lambda r: _num(r["ratio"]))
        x = [_num(r["ratio"]) for r in group]
        tp_ax.plot(x, [_num(r["tp_share"]) for r in group], marker="o", label=name)
        fp_ax.plot(x, [_num(r["fp_share"]) for r in group], marker="o", label=name)
    tp_ax.set(xlabel="ratio threshold", ylabel="TP share", title="True positives")
    fp_ax.set(xlabel="ratio threshold", ylabel="FP share", title="False positives")
    tp_ax.legend(fontsize=7)
    return fig


def error_vs_features(rows: Sequence[dict[str, Any]]) -> Any | None:
    """Median heading error against the feature count, a line per detector and estimator."""
    rows = _ok(rows, "eval")
    if len({r["features"] for r in rows}) < 2:
        return None
    fig, ax = _pyplot().subplots(figsize=(6, 4))
    for name, group in _groups(rows, ["source", "detector", "estimator", "ratio"]).items():
        group = sorted(group, key=lambda r: _num(r["features"]))
        ax.plot([_num(r["features"]) for r in group], [_num(r["median_error_deg"]) for r in group], marker="o", label=name)
    ax.set(xlabel="features per image", ylabel="median heading error (°)", title="Error against feature count")
    ax.legend(fontsize=7)
    return fig


def track_errors(rows: Sequence[dict[str, Any]]) -> Any | None:
    """Mean absolute yaw error against frames per second, per method."""
    rows = _ok(rows, "track")
    if not rows:
        return None
    fig, ax = _pyplot().subplots(figsize=(6, 4))
    for name, group in _groups(rows, ["method"]).items():
        ax.scatter([_num(r["fps"]) for r in group], [_num(r["mean_abs_deg"]) for r in group], label=name)
    ax.set(xlabel="frames per second", ylabel="mean |yaw error| (°)", title="UAV sequences: error against speed")
    ax.legend(fontsize=8)
    return fig


def _text(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return "" if value is None else str(value)


def sweep_html(rows: Sequence[dict[str, Any]]) -> str:
    """The report page for the result rows."""
    figures = []
    for title, plot in (
        ("Accuracy against frames per second", accuracy_vs_fps),
        ("TP / FP against the ratio threshold", tp_fp_vs_ratio),
        ("Error against feature count", error_vs_features),
        ("UAV: yaw error against frames per second", track_errors),
    ):
        fig = plot(rows)
        if fig is not None:
            image = f"<img alt='{html.escape(title)}' src='data:image/png;base64,{_png(fig)}'>"
            figures.append(f"<figure>{image}<figcaption>{html.escape(title)}</figcaption></figure>")
    head = "".join(f"<th>{c}</th>" for c in TABLE_COLUMNS)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_text(r.get(c)))}</td>" for c in TABLE_COLUMNS) + "</tr>" for r in rows)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>viscompass sweep</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em; color: #222; }}
table {{ border-collapse: collapse; font-size: 13px; }}
th, td {{ border: 1px solid #ccc; padding: 3px 6px; text-align: right; }}
figure {{ display: inline-block; margin: 1em; vertical-align: top; }}
</style></head><body>
<h1>viscompass sweep</h1>
<p>{len(rows)} cells. TP: heading within the window and confidence at or above the threshold; FP: a wrong heading
that confident (shares of all test images). Timings (fps, cell_s) are measured and vary from run to run.</p>
{"".join(figures)}
<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>
</body></html>
"""


def write_sweep_report(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    """Write :func:`sweep_html` atomically to ``path``."""
    write_bytes_atomic(path, sweep_html(rows).encode("utf-8"))
    return path
