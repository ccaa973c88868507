"""Evaluation outputs: ``metrics.json``, predictions CSVs, plots and a self-contained
``report.html``, plus the terminal summary table."""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..atomic import write_bytes_atomic
from ..io.predictions import save_rows
from . import plots
from .metrics import operating_points
from .out_of_map import reliability, reliability_html
from .runner import Run, correct_mask, position_scores

COLUMNS = (
    ("run", "{}"),
    ("n", "{}"),
    ("TP", "{:.1%}"),
    ("FP", "{:.2%}"),
    ("AUC", "{:.3f}"),
    ("median err", "{:.2f}°"),
    ("p90 err", "{:.1f}°"),
    ("≤10°", "{:.0%}"),
    ("≤45°", "{:.0%}"),
    ("side acc", "{:.1%}"),
    ("pose", "{:.0%}"),
    ("pos err", "{:.2f} m"),
    ("fps", "{:.1f}"),
)


def _row(run: Run) -> list[str]:
    s = run.scores
    assert s is not None
    pose = position_scores(run)
    values = [
        run.name + (" (cal.)" if run.calibration else ""),
        s.n,
        s.tp_share,
        s.fp_share,
        s.roc_auc,
        s.median_error_deg,
        s.p90_error_deg,
        s.within_10,
        s.within_45,
        s.field_side_accuracy,
        pose["pose_share"],
        pose["median_position_error_m"],
        run.timing_ms["fps"],
    ]
    out = []
    for (_, fmt), v in zip(COLUMNS, values):
        out.append("n/a" if isinstance(v, float) and math.isnan(v) else fmt.format(v))
    return out


def summary_table(runs: Sequence[Run]) -> str:
    rows = [[c for c, _ in COLUMNS]] + [_row(r) for r in runs]
    widths = [max(len(r[i]) for r in rows) for i in range(len(COLUMNS))]
    lines = ["  ".join(cell.rjust(w) if i else cell.ljust(w) for i, (cell, w) in enumerate(zip(r, widths))) for r in rows]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def metrics_dict(runs: Sequence[Run], setup: dict[str, Any]) -> dict[str, Any]:
    results = {}
    for run in runs:
        assert run.scores is not None and run.raw_scores is not None
        results[run.name] = {
            "detector": run.detector,
            "estimator": run.estimator,
            **run.scores.to_dict(),
            "confidence": "calibrated (out-of-fold)" if run.calibration else "raw",
            "raw_confidence_scores": run.raw_scores.to_dict(),
            "calibration": run.calibration.to_dict() if run.calibration else None,
            "operating_points": _operating_points(run, float(setup["window_deg"])),
            "reliability": reliability(run, float(setup["window_deg"])),
            **position_scores(run),
            **run.timing_ms,
        }
    return {"setup": setup, "results": results}


def _operating_points(run: Run, window_deg: float) -> list[dict[str, float]]:
    return operating_points(correct_mask(run.records, window_deg), [r.confidence for r in run.records])


def _operating_table(runs: Sequence[Run], window_deg: float) -> str:
    points = {run.name: _operating_points(run, window_deg) for run in runs}
    thresholds = [p["threshold"] for p in next(iter(points.values()))] if points else []
    head = "".join(f"<th>conf ≥ {t:g}: TP / FP</th>" for t in thresholds)
    body = "".join(
        f"<tr><td>{html.escape(name)}</td>"
        + "".join(f"<td>{p['tp_share']:.1%} / {p['fp_share']:.2%}</td>" for p in pts)
        + "</tr>"
        for name, pts in points.items()
    )
    return f"<h2>Operating points</h2><table><thead><tr><th>run</th>{head}</tr></thead><tbody>{body}</tbody></table>"


def write_report(
    out: Path,
    runs: Sequence[Run],
    setup: dict[str, Any],
    arrow_heading_deg: float = 0.0,
    field_size: tuple[float, float] | None = None,
) -> dict[str, Path]:
    """Write everything into ``out``; returns the files by name."""
    out.mkdir(parents=True, exist_ok=True)
    threshold, window = float(setup["threshold"]), float(setup["window_deg"])
    files: dict[str, Path] = {}
    for run in runs:
        path = out / f"predictions_{run.name}.csv"
        save_rows(path, run.prediction_rows(), details=True)
        files[path.name] = path
    figures: list[tuple[str, Path]] = [
        ("ROC curves", plots.plot_roc(runs, window, out / "roc.png")),
        ("Confusion matrices", plots.plot_confusion(runs, threshold, out / "confusion.png")),
        ("Error vs confidence", plots.plot_error_vs_confidence(runs, window, out / "error_vs_confidence.png")),
        ("Reliability (raw and calibrated)", plots.plot_reliability(runs, window, out / "reliability.png")),
        ("Processing rate", plots.plot_rates(runs, out / "rate.png")),
    ]
    for run in runs:
        arrows = plots.plot_arrow_field(run, arrow_heading_deg, window, out / f"arrows_{run.name}.png", field_size)
        if arrows is not None:
            figures.append((f"Arrow field {run.name}", arrows))
    for _, path in figures:
        files[path.name] = path
    metrics = metrics_dict(runs, setup)
    write_bytes_atomic(out / "metrics.json", json.dumps(metrics, indent=2, default=_json_default).encode())
    files["metrics.json"] = out / "metrics.json"
    write_bytes_atomic(out / "report.html", _html(runs, setup, figures).encode("utf-8"))
    files["report.html"] = out / "report.html"
    return files


def _json_default(value: Any) -> Any:
    if isinstance(value, float) and math.isnan(value):
        return None
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _html(runs: Sequence[Run], setup: dict[str, Any], figures: list[tuple[str, Path]]) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c, _ in COLUMNS)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(v)}</td>" for v in _row(r)) + "</tr>" for r in runs)
    setup_items = "".join(f"<li><b>{html.escape(str(k))}</b>: {html.escape(str(v))}</li>" for k, v in setup.items())
    images = "".join(
        f"<figure><img alt='{html.escape(title)}' src='data:image/png;base64,{base64.b64encode(path.read_bytes()).decode()}'>"
        f"<figcaption>{html.escape(title)}</figcaption></figure>"
        for title, path in figures
    )
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>viscompass evaluation</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em; color: #222; }}
table {{ border-collapse: collapse; font-size: 14px; }}
th, td {{ border: 1px solid #ccc; padding: 4px 8px; text-align: right; }}
td:first-child, th:first-child {{ text-align: left; }}
figure {{ display: inline-block; margin: 1em; vertical-align: top; }}
img {{ max-width: 900px; }}
</style></head><body>
<h1>viscompass evaluation</h1>
<ul>{setup_items}</ul>
<p>TP: heading within ±{setup["window_deg"]}° and confidence ≥ {setup["threshold"]}; FP: wrong heading with confidence ≥
{setup["threshold"]} (shares of all test images, as in the seed paper's section 4.1).</p>
<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>
{_operating_table(runs, float(setup["window_deg"]))}
{reliability_html(runs, float(setup["window_deg"]))}
{images}
</body></html>
"""
