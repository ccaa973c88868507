"""Evaluation outputs: ``metrics.json``, predictions CSVs, plots and a self-contained
``report.html``, plus the terminal summary table."""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..atomic import write_bytes_atomic
from ..io.predictions import save_rows
from . import plots
from .metrics import operating_points
from .out_of_map import reliability, reliability_html
from .runner import Run, correct_mask, position_scores

#: The seed paper's result (Baumann et al., section 4.1: SIFT in a real RoboCup hall).
PAPER_TP, PAPER_FP = 0.57, 0.008

#: (header, format, applies): a column is shown when ``applies`` holds for some run.
Column = tuple[str, str, Callable[[Run], bool]]


def _always(_run: Run) -> bool:
    return True


def _has_pose(run: Run) -> bool:
    return any(r.position is not None for r in run.records)


COLUMNS: tuple[Column, ...] = (
    ("run", "{}", _always),
    ("n", "{}", _always),
    ("TP", "{:.1%}", _always),
    ("FP", "{:.2%}", _always),
    ("AUC", "{:.3f}", _always),
    ("median err", "{:.2f}°", _always),
    ("p90 err", "{:.1f}°", _always),
    ("≤10°", "{:.0%}", _always),
    ("≤45°", "{:.0%}", _always),
    ("side acc", "{:.1%}", _always),
    ("pose", "{:.0%}", _has_pose),
    ("pos err", "{:.2f} m", _has_pose),
    ("fps", "{:.1f}", _always),
)

#: What the columns and marks mean, for the report and the terminal's footnote.
LEGEND = {
    "TP": "heading within the window and confidence at least the threshold (share of all views)",
    "FP": "heading outside the window with confidence at least the threshold (share of all views)",
    "AUC": "area under the ROC curve of the confidence as a detector of a correct heading",
    "side acc": "share of views whose P(facing the opponent half) is on the right side of 0.5",
    "pose": "share of views with a solved position (multi-position maps)",
    "pos err": "median position error of the solved views",
    "(cal.)": "the confidence is calibrated out-of-fold (isotonic, per field position): 0.8 means right 8 times in 10",
}


def columns(runs: Sequence[Run]) -> list[Column]:
    """The columns that apply to ``runs``: the position columns only when some view solved a pose."""
    return [c for c in COLUMNS if any(c[2](run) for run in runs)]


def _values(run: Run) -> dict[str, object]:
    s = run.scores
    assert s is not None
    pose = position_scores(run)
    return {
        "run": run.name + (" (cal.)" if run.calibration else ""),
        "n": s.n,
        "TP": s.tp_share,
        "FP": s.fp_share,
        "AUC": s.roc_auc,
        "median err": s.median_error_deg,
        "p90 err": s.p90_error_deg,
        "≤10°": s.within_10,
        "≤45°": s.within_45,
        "side acc": s.field_side_accuracy,
        "pose": pose["pose_share"],
        "pos err": pose["median_position_error_m"],
        "fps": run.timing_ms["fps"],
    }


def _row(run: Run, cols: Sequence[Column]) -> list[str]:
    values = _values(run)
    out = []
    for name, fmt, _ in cols:
        v = values[name]
        out.append("n/a" if isinstance(v, float) and math.isnan(v) else fmt.format(v))
    return out


def summary_table(runs: Sequence[Run]) -> str:
    """The terminal's table: one row per run, the columns that apply."""
    cols = columns(runs)
    rows = [[c[0] for c in cols]] + [_row(r, cols) for r in runs]
    widths = [max(len(r[i]) for r in rows) for i in range(len(cols))]
    lines = ["  ".join(cell.rjust(w) if i else cell.ljust(w) for i, (cell, w) in enumerate(zip(r, widths))) for r in rows]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def headline(runs: Sequence[Run], setup: dict[str, Any]) -> str:
    """The main result in one sentence, beside the seed paper's."""
    scored = [r for r in runs if r.scores is not None]
    if not scored:
        return "No run could be scored."
    best = max(scored, key=lambda r: (r.scores.tp_share - r.scores.fp_share) if r.scores else -1.0)
    s = best.scores
    assert s is not None
    conf = "calibrated confidence" if best.calibration else "confidence"
    return (
        f"Best run: {best.name}, {s.tp_share:.1%} of {s.n} test views correct (within ±{setup['window_deg']:g}°) "
        f"at {conf} ≥ {setup['threshold']:g}, with {s.fp_share:.2%} confidently wrong; "
        f"the seed paper reports {PAPER_TP:.0%} TP and {PAPER_FP:.1%} FP with SIFT in a real hall."
    )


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


def _figure(title: str, path: Path, note: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    caption = html.escape(title) + (f" <span class='note'>{html.escape(note)}</span>" if note else "")
    return (
        f"<figure><img alt='{html.escape(title)}' src='data:image/png;base64,{data}'><figcaption>{caption}</figcaption></figure>"
    )


#: What the marks of each figure mean, by file name prefix.
FIGURE_NOTES = {
    "roc": "One curve per run; the dashed diagonal is chance.",
    "confusion": "Rows: the truth (heading correct or wrong); columns: confidence below or at least the threshold.",
    "error_vs_confidence": "One dot per view; the red dashed line is the correctness window.",
    "reliability": "Share correct per confidence bin, raw and calibrated; the diagonal is perfect calibration.",
    "rate": "Mean time per frame of each stage; the label is frames per second.",
    "arrows": "One arrow per test position, for its view facing about the given heading: the arrow points along the answer, "
    "its length is the confidence and its colour the error; red circles: confident but wrong; grey x: no answer; "
    "black bars: the goals.",
}


def _setup_table(setup: dict[str, Any]) -> str:
    def show(v: Any) -> str:
        if isinstance(v, (list, tuple)):
            return ", ".join(str(x) for x in v)
        if isinstance(v, bool):
            return "yes" if v else "no"
        return str(v)

    rows = "".join(
        f"<tr><th>{html.escape(str(k).replace('_', ' '))}</th><td>{html.escape(show(v))}</td></tr>" for k, v in setup.items()
    )
    return f"<h2>Parameters</h2><table class='setup'>{rows}</table>"


def _summary_section(runs: Sequence[Run], setup: dict[str, Any]) -> str:
    cols = columns(runs)
    head = "".join(f"<th>{html.escape(c[0])}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(v)}</td>" for v in _row(r, cols)) + "</tr>" for r in runs)
    shown = {c[0] for c in cols} | {"(cal.)"}
    legend = "".join(f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>" for k, v in LEGEND.items() if k in shown)
    return (
        f"<h2>Summary</h2><table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
        f"<p>Window ±{setup['window_deg']}°, threshold {setup['threshold']}, as in the seed paper's section 4.1.</p>"
        f"<dl class='legend'>{legend}</dl>"
    )


def _figures_section(figures: list[tuple[str, Path]]) -> str:
    def note(path: Path) -> str:
        return next((text for prefix, text in FIGURE_NOTES.items() if path.stem.startswith(prefix)), "")

    items = "".join(_figure(title, path, note(path)) for title, path in figures)
    return f"<h2>Figures</h2>{items}"


def _sections(runs: Sequence[Run], setup: dict[str, Any], figures: list[tuple[str, Path]]) -> list[str]:
    """The report's sections in order; a new section is one more entry here."""
    return [
        _summary_section(runs, setup),
        _operating_table(runs, float(setup["window_deg"])),
        reliability_html(runs, float(setup["window_deg"])),
        _figures_section(figures),
        _setup_table(setup),
    ]


STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1000px; padding: 0 1em; color: #222; }
p.headline { font-size: 1.15em; background: #eef4fb; border-left: 4px solid #3a78c2; padding: 0.6em 0.9em; }
table { border-collapse: collapse; font-size: 14px; margin: 0.5em 0; }
th, td { border: 1px solid #ccc; padding: 4px 8px; text-align: right; }
td:first-child, th:first-child, table.setup td { text-align: left; }
dl.legend { display: grid; grid-template-columns: max-content auto; gap: 2px 12px; font-size: 13px; }
dl.legend dt { font-weight: bold; } dl.legend dd { margin: 0; }
figure { margin: 1.5em 0; }
figure img { display: block; max-width: 100%; height: auto; }
figcaption { font-weight: bold; } figcaption .note { font-weight: normal; color: #555; }
"""


def _html(runs: Sequence[Run], setup: dict[str, Any], figures: list[tuple[str, Path]]) -> str:
    body = "\n".join(_sections(runs, setup, figures))
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>viscompass evaluation</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>{STYLE}</style></head><body>
<h1>viscompass evaluation</h1>
<p class="headline">{html.escape(headline(runs, setup))}</p>
{body}
</body></html>
"""
