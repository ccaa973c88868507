"""Views of other scenes as the calibration's negatives, and reliability in and out of the map."""

import math

import numpy as np
import pytest

from tests.support.maps import make_map
from viscompass.evaluation.out_of_map import (
    LOW_CONFIDENCE,
    calibrate_with_other_scenes,
    other_scene_records,
    reliability,
    reliability_html,
)
from viscompass.evaluation.runner import Record, Run
from viscompass.synthetic.other_scenes import render_other_scenes


def record(name, truth, heading, raw, x=None):
    return Record(name, truth, x, None if x is None else 0.0, heading, raw, raw, 10, 1.0, 0.5, 0.5, 0.0, 0.0, 0.0)


def hall_like_run(rng):
    """In-map views that are right even at a low raw confidence (the case that made the floor)."""
    records = []
    for i in range(120):
        raw = float(rng.uniform(0.04, 1.0))
        wrong = rng.uniform() < 0.05
        records.append(record(f"t{i}", 90.0, 270.0 if wrong else 91.0, raw, x=float(i % 6)))
    return Run("orb", "default", records)


def test_other_scenes_pull_the_calibrated_confidence_of_low_raw_views_to_zero():
    rng = np.random.default_rng(0)
    run = hall_like_run(rng)
    others = [
        record(f"{src}#{k}", math.nan, float(rng.uniform(0, 360)), float(rng.uniform(0.0, 0.03)))
        for src in "abc"
        for k in range(10)
    ]
    calibrate_with_other_scenes(run, others, 45.0)
    assert run.calibration is not None and run.calibration(0.0) == 0.0
    assert float(run.calibration(0.03)) <= LOW_CONFIDENCE
    assert float(run.calibration(0.9)) > 0.85  # the mapped scene's confident views stay confident
    # every other scene's view is calibrated by a curve fitted without its scene: still ~0 (where
    # the raw confidences of other scenes lie; a scene above all of them would be lifted: the raw
    # confidence itself must be ~0 for chance matches, see estimators.chance_peak)
    calibrated = np.array([r.confidence for r in run.other_scenes])
    assert np.mean(calibrated <= LOW_CONFIDENCE) >= 0.75 and calibrated.max() < 0.15
    rel = reliability(run, 45.0)
    assert rel["out_of_map"]["n"] == 30 and rel["out_of_map"]["share_low_reported"] == np.mean(calibrated <= LOW_CONFIDENCE)
    assert rel["out_of_map"]["ece_reported"] == pytest.approx(np.mean([r.confidence for r in run.other_scenes]))
    assert rel["in_map"]["n"] == 120 and rel["in_map"]["ece_reported"] < rel["in_map"]["ece_raw"]
    html = reliability_html([run], 45.0)
    assert "Reliability in and out of the map" in html and "orb_default" in html


def test_calibration_needs_views_of_the_mapped_scene():
    run = Run("orb", "default", [record("t0", 90.0, 91.0, 0.5)])
    with pytest.raises(ValueError, match="two distinct confidence values"):
        calibrate_with_other_scenes(run, [record("a#0", math.nan, 10.0, 0.01)], 45.0)


def test_a_panorama_the_map_holds_is_no_other_scene(panorama, small_camera):
    """A map of the shipped courtyard explains the courtyard's views: they are dropped, the
    aerial photo's and the noise frames' are kept, with raw confidences near 0."""
    fmap = make_map(panorama, small_camera, [22.5 * i for i in range(16)])
    views = render_other_scenes(small_camera, views=6, noise=4, seed=3)
    dropped = []
    records = other_scene_records(fmap, views, ["default", "seed"], small_camera, dropped.append)
    assert dropped == ["panorama:blender-courtyard"]
    # the courtyard and its mirror image go; 6 aerial crops, 8 patterns and 4 noise frames stay
    assert set(records) == {"default", "seed"} and len(records["default"]) == len(records["seed"]) == 18
    assert all(not r.file.startswith("panorama") and math.isnan(r.truth_deg) for r in records["default"])
    assert max(r.raw_confidence for r in records["default"]) <= LOW_CONFIDENCE
