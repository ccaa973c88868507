"""``viscompass.evaluation.sweep_report``: the trade-off plots drawn from result rows."""

from __future__ import annotations

from viscompass.evaluation.sweep_report import (
    accuracy_vs_fps,
    error_vs_features,
    sweep_html,
    tp_fp_vs_ratio,
    track_errors,
    write_sweep_report,
)


def row(detector, features, ratio, **values):
    base = {"cell": f"{detector}{features}{ratio}", "kind": "eval", "status": "ok", "source": "d", "estimator": "default"}
    base |= {"detector": detector, "features": features, "ratio": ratio, "threshold": 0.5, "fps": 20.0, "within_45": 0.5}
    return base | {"tp_share": 0.4, "fp_share": 0.01, "median_error_deg": 3.0} | values


ROWS = [row(d, f, r) for d in ("orb", "sift") for f in (500, 1000) for r in (0.7, 0.8)]


def test_each_plot_has_a_line_or_point_set_per_group():
    fig = accuracy_vs_fps(ROWS)
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["detector=orb", "detector=sift"]
    fig = tp_fp_vs_ratio(ROWS)
    assert len(fig.axes[0].lines) == 4 and list(fig.axes[0].lines[0].get_xdata()) == [0.7, 0.8]
    fig = error_vs_features(ROWS)
    assert len(fig.axes[0].lines) == 4 and list(fig.axes[0].lines[0].get_xdata()) == [500, 1000]


def test_a_plot_over_an_axis_that_does_not_vary_is_left_out(tmp_path):
    same = [r for r in ROWS if r["ratio"] == 0.8 and r["features"] == 500] + [{"cell": "x", "kind": "eval", "status": "failed"}]
    assert tp_fp_vs_ratio(same) is None and error_vs_features(same) is None and track_errors(same) is None
    page = sweep_html(same)
    assert page.count("<img") == 1 and page.count("<tr>") == 4 and "failed" in page
    tracks = [{"cell": "t", "kind": "track", "status": "ok", "method": "pl", "fps": 90.0, "mean_abs_deg": 0.4}]
    assert write_sweep_report(tmp_path / "r.html", tracks).read_text().count("<img") == 1
