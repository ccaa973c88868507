"""Views the map cannot explain: negatives for the calibration, and reliability in and out of the map.

``eval --calibrate`` and ``demo`` fit the confidence calibration on the test set *and* on views
of other scenes (:func:`viscompass.synthetic.other_scenes.render_other_scenes`: the shipped
CC0 panorama, also mirrored, and aerial photo, repetitive patterns, noise frames, and the
user's ``eval --negatives DIR``). Every such view's heading is wrong by
construction. Together they get the weight of the in-map views (a prior of one half that a
view shows a scene the map does not hold), so the curve is ``P(heading correct | raw
confidence)`` over both, and ~0 where only other scenes' raw confidences lie.

A panorama whose views the map answers with one constant heading offset is the map's own
scene (:func:`~viscompass.synthetic.other_scenes.explains_scene`, e.g. a map of the shipped
courtyard): its views are dropped (the report's setup lists it) instead of being taught as wrong.

The reliability (expected calibration error, ECE) is reported for the in-map and the
out-of-map views apart: a good overall ECE can hide a confidence of 0.7 on every view of
another scene.
"""

from __future__ import annotations

import functools
import html
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..absolute.calibration import cross_validated_confidence, fit_calibration
from ..absolute.compass import AbsoluteCompass, CompassSettings
from ..absolute.feature_map import FeatureMap
from ..camera import CameraModel
from ..synthetic.other_scenes import MIRRORED, OtherView, explains_scene, render_other_scenes
from .metrics import expected_calibration_error
from .runner import Record, Run, correct_mask

#: A confidence at or below this counts as "not trusted" (the issue's target: <= 0.1 for 99% of other scenes).
LOW_CONFIDENCE = 0.1
#: Least share of the calibration's weight one step of the curve rests on (``fit_calibration``).
MIN_STEP_SHARE = 0.02


def other_scene_records(
    fmap: FeatureMap,
    views: Sequence[OtherView],
    estimators: Sequence[str],
    camera: CameraModel,
    dropped: Callable[[str], object] = lambda _m: None,
    settings: CompassSettings | None = None,
) -> dict[str, list[Record]]:
    """Predict every view of another scene with each estimator (raw confidences; truth ``nan``),
    with the compass ``settings`` (default: the defaults; their estimator is replaced).

    Views of a panorama that the map explains (one constant offset, judged on the first
    estimator's answers with a raw confidence above :data:`LOW_CONFIDENCE`) are left out, with
    those of its mirror image, and their source is passed to ``dropped``.
    """
    base = settings or CompassSettings()
    compasses = {e: AbsoluteCompass(fmap, replace(base, estimator=e, calibrated=False), camera=camera) for e in estimators}
    first = compasses[estimators[0]]
    records: dict[str, list[Record]] = {e: [] for e in estimators}
    for view in views:
        t0 = time.perf_counter()
        detections = first.detect(view.image, camera)
        detect_s = time.perf_counter() - t0
        for e, compass in compasses.items():
            p = compass.predict_features(detections, detect_s)
            est = p.estimate
            std = math.degrees(est.heading_std) if est.heading is not None else None
            records[e].append(
                Record(
                    file=view.name,
                    truth_deg=math.nan,
                    x=None,
                    y=None,
                    heading_deg=p.heading_deg,
                    raw_confidence=est.confidence,
                    confidence=est.confidence,
                    matches=est.matches,
                    heading_std_deg=std,
                    p_side_if_right=0.5,
                    p_side_if_wrong=0.5,
                    detect_s=detect_s,
                    match_s=p.match_s,
                    estimate_s=p.estimate_s,
                    method=p.method,
                )
            )
    by_name = {r.file: r for r in records[estimators[0]]}
    explained = set()
    for source in sorted({v.source for v in views if v.heading is not None}):
        own = [v for v in views if v.source == source]
        # only confident answers count: chance answers of a foreign scene agree now and then
        answers = [by_name[v.name].heading_deg if by_name[v.name].raw_confidence > LOW_CONFIDENCE else None for v in own]
        if explains_scene([v.heading or 0.0 for v in own], [None if a is None else math.radians(a) for a in answers]):
            explained.add(source)
            dropped(source)
    keep = [v.source not in explained and v.source.removesuffix(MIRRORED) not in explained for v in views]
    return {e: [r for r, k in zip(recs, keep) if k] for e, recs in records.items()}


def render_and_predict(
    fmap: FeatureMap,
    estimators: Sequence[str],
    camera: CameraModel,
    dropped: Callable[[str], object] = lambda _m: None,
    seed: int = 0,
    settings: CompassSettings | None = None,
    *,
    photos: Sequence[Path] = (),
    on_bad: Callable[[Path, str], object] | None = None,
) -> dict[str, list[Record]]:
    """:func:`other_scene_records` for the default other scenes rendered with ``camera`` (rendered
    once per camera and seed in a process: a sweep's cells and an eval's detectors share them), and
    views of ``photos`` (the user's images of other places; ``on_bad`` as in
    :func:`~viscompass.synthetic.other_scenes.render_other_scenes`)."""
    if photos:
        views = render_other_scenes(camera, seed=seed, photos=photos, on_bad=on_bad)
    else:
        views = list(_rendered(camera, seed))
    return other_scene_records(fmap, views, estimators, camera, dropped, settings)


@functools.lru_cache(maxsize=4)
def _rendered(camera: CameraModel, seed: int) -> tuple[OtherView, ...]:
    return tuple(render_other_scenes(camera, seed=seed))


def source_of(record: Record) -> str:
    """The other scene a record's view shows (its name up to ``#``)."""
    return record.file.split("#", 1)[0]


def calibrate_with_other_scenes(
    run: Run, others: Sequence[Record], window_deg: float, *, min_step_share: float = MIN_STEP_SHARE
) -> None:
    """Fit the run's calibration on its in-map records and the views of other scenes (all
    wrong), and replace both sets' confidences by out-of-fold calibrated ones: in-map views
    grouped by field position (or image), other scenes by scene, so none calibrates itself.
    ``min_step_share`` is :func:`~viscompass.absolute.calibration.fit_calibration`'s."""
    n_in, n_out = len(run.records), len(others)
    if np.unique([r.raw_confidence for r in run.records]).size < 2:  # nothing of the map's own scene to calibrate
        raise ValueError("calibration needs at least two distinct confidence values of the test set")
    everything = list(run.records) + list(others)
    raw = np.array([r.raw_confidence for r in everything])
    correct = np.r_[correct_mask(run.records, window_deg), np.zeros(n_out, dtype=bool)]
    weights = np.r_[np.ones(n_in), np.full(n_out, n_in / max(1, n_out))]
    groups = [f"{r.x},{r.y}" if r.x is not None else r.file for r in run.records] + [f"other:{source_of(r)}" for r in others]
    run.calibration = fit_calibration(raw, correct, window_deg, weights, min_step_share=min_step_share)
    calibrated = cross_validated_confidence(raw, correct, groups, window_deg, weights=weights, min_step_share=min_step_share)
    fixed = [r if r.failed or r.heading_deg is None else replace(r, confidence=float(c)) for r, c in zip(everything, calibrated)]
    run.records, run.other_scenes = fixed[:n_in], fixed[n_in:]


def reliability(run: Run, window_deg: float) -> dict[str, Any]:
    """ECE of the raw and of the reported confidences, in the map and out of it, with the
    share of other-scene views at or below :data:`LOW_CONFIDENCE` and their highest confidence."""
    correct = correct_mask(run.records, window_deg)
    out: dict[str, Any] = {"in_map": {"n": len(run.records)}, "out_of_map": {"n": len(run.other_scenes)}}
    for key, attr in (("raw", "raw_confidence"), ("reported", "confidence")):
        inside = np.array([getattr(r, attr) for r in run.records], dtype=np.float64)
        out["in_map"][f"ece_{key}"] = expected_calibration_error(inside, correct) if inside.size else math.nan
        outside = np.array([getattr(r, attr) for r in run.other_scenes], dtype=np.float64)
        part = out["out_of_map"]
        part[f"ece_{key}"] = expected_calibration_error(outside, np.zeros(outside.size, bool)) if outside.size else math.nan
        part[f"share_low_{key}"] = float(np.mean(outside <= LOW_CONFIDENCE)) if outside.size else math.nan
        part[f"max_{key}"] = float(outside.max()) if outside.size else math.nan
    return out


def reliability_html(runs: Sequence[Run], window_deg: float) -> str:
    """The report's section: reliability in the map and out of it, per run."""
    cells = []
    for run in runs:
        rel = reliability(run, window_deg)
        inside, outside = rel["in_map"], rel["out_of_map"]
        values = [
            inside["n"],
            inside["ece_raw"],
            inside["ece_reported"],
            outside["n"],
            outside["ece_raw"],
            outside["ece_reported"],
            outside["share_low_reported"],
            outside["max_reported"],
        ]
        text = [str(v) if isinstance(v, int) else ("n/a" if math.isnan(v) else f"{v:.3f}") for v in values]
        cells.append(f"<tr><td>{html.escape(run.name)}</td>" + "".join(f"<td>{t}</td>" for t in text) + "</tr>")
    titles = ("run", "in map: n", "ECE raw", "ECE", "other scenes: n", "ECE raw", "ECE", f"conf ≤ {LOW_CONFIDENCE}", "max conf")
    head = "".join(f"<th>{h}</th>" for h in titles)
    return (
        "<h2>Reliability in and out of the map</h2><p>Expected calibration error of the raw and the reported confidence "
        "on the test views (in the map) and on views of other scenes (panoramas and their mirror images, aerial crops, "
        "patterns, your negatives, noise: every heading "
        "wrong, so their ECE is their mean confidence).</p>"
        f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(cells)}</tbody></table>"
    )
