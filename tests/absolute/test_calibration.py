import numpy as np
import pytest

from viscompass.absolute import AbsoluteCompass, CompassSettings
from viscompass.absolute.calibration import ConfidenceCalibration, cross_validated_confidence, fit_calibration
from viscompass.absolute.mapfile import map_from_bytes, map_to_bytes
from viscompass.errors import MapFormatError
from viscompass.synthetic.panorama import render_view


def test_isotonic_fit_is_monotone_and_probability_like():
    rng = np.random.default_rng(0)
    raw = rng.uniform(0, 1, 2000)
    correct = rng.uniform(0, 1, 2000) < raw**3  # raw confidence over-states P(correct)
    cal = fit_calibration(raw, correct, 45.0)
    assert cal.raw[0] == 0.0 and cal.raw[-1] == 1.0
    grid = np.linspace(0, 1, 11)
    values = cal(grid)
    assert np.all(np.diff(values) >= 0) and values.min() >= 0 and values.max() <= 1
    np.testing.assert_allclose(cal([0.5, 0.9]), [0.125, 0.729], atol=0.08)


def test_round_trip_and_validation():
    cal = ConfidenceCalibration((0.0, 0.5, 1.0), (0.0, 0.2, 0.9), 45.0, 10)
    assert ConfidenceCalibration.from_dict(cal.to_dict()) == cal
    assert cal(0.75) == pytest.approx(0.55)
    with pytest.raises(ValueError):
        ConfidenceCalibration((0.0, 1.0), (0.8, 0.2), 45.0, 10)  # decreasing


def test_cross_validation_uses_other_groups_only():
    raw = np.array([0.1, 0.9, 0.1, 0.9])
    correct = np.array([False, True, False, True])
    out = cross_validated_confidence(raw, correct, ["a", "a", "b", "b"], 45.0, folds=2)
    np.testing.assert_allclose(out, [0.0, 1.0, 0.0, 1.0])


def test_map_carries_calibration_and_compass_applies_it(orb_map, panorama, small_camera):
    from dataclasses import replace

    cal = ConfidenceCalibration((0.0, 1.0), (0.0, 0.5), 45.0, 100)  # halves every confidence
    fmap = map_from_bytes(map_to_bytes(replace(orb_map, calibration={"default": cal.to_dict()})))
    image = render_view(panorama, small_camera, 1.0)
    p = AbsoluteCompass(fmap).predict(image)
    assert p.confidence == pytest.approx(0.5 * p.raw_confidence)
    raw = AbsoluteCompass(fmap, CompassSettings(calibrated=False)).predict(image)
    assert raw.confidence == pytest.approx(p.raw_confidence)
    seed = AbsoluteCompass(fmap, CompassSettings(estimator="seed")).predict(image)
    assert seed.confidence == seed.raw_confidence  # no calibration stored for the seed estimator


def test_malformed_calibration_in_a_map_is_refused(orb_map):
    from dataclasses import replace

    bad = replace(orb_map, calibration={"default": {"raw": [0, 1], "calibrated": [1, 0], "window_deg": 45, "n_samples": 3}})
    with pytest.raises(MapFormatError, match="inconsistent content"):
        map_from_bytes(map_to_bytes(bad))


def test_a_raw_confidence_of_zero_stays_zero():
    """In-map views alone: the worst of them are still mostly right, and the old curve lifted every
    raw confidence near 0 to that (0.6 and more for a view of another scene)."""
    raw = np.array([0.02, 0.03, 0.05, 0.1, 0.5, 0.8, 0.9, 0.95])
    correct = np.array([True, True, False, True, True, True, True, True])
    cal = fit_calibration(raw, correct, 45.0)
    assert cal.raw[0] == 0.0 and cal.calibrated[0] == 0.0
    assert cal(0.0) == 0.0 and cal(0.01) < cal(0.02)


def test_weighted_negatives_pull_the_low_end_to_zero():
    rng = np.random.default_rng(1)
    inside = rng.uniform(0.0, 1.0, 200)
    ok = rng.uniform(0, 1, 200) < 0.6 + 0.4 * inside  # the mapped scene: mostly right even at low raw
    outside = rng.uniform(0.0, 0.08, 40)  # other scenes: all wrong, all low
    raw = np.r_[inside, outside]
    correct = np.r_[ok, np.zeros(40, bool)]
    unweighted = fit_calibration(inside, ok, 45.0)
    weighted = fit_calibration(raw, correct, 45.0, np.r_[np.ones(200), np.full(40, 5.0)])
    assert unweighted(0.04) > 0.3
    assert weighted(np.linspace(0.0, 0.07, 8)).max() <= 0.1
    assert weighted(0.9) == pytest.approx(unweighted(0.9), abs=0.1)  # the in-map range keeps its curve
    folds = cross_validated_confidence(
        raw, correct, ["a"] * 100 + ["b"] * 100 + ["o"] * 40, 45.0, weights=np.r_[np.ones(200), np.full(40, 5.0)]
    )
    assert folds.shape == raw.shape and np.all((folds >= 0) & (folds <= 1))


def test_a_step_on_a_few_views_is_pooled_with_the_step_below():
    """Negatives at raw 0, two in-map views just above them (one right), then a large well-
    supported block: unpooled, raw 0.01 is lifted to 0.5; pooled, it stays ~0 and the
    supported block keeps its accuracy."""
    raw = np.r_[np.zeros(100), 0.01, 0.012, np.linspace(0.2, 1.0, 100)]
    correct = np.r_[np.zeros(100, bool), True, False, np.ones(100, bool)]
    plain = fit_calibration(raw, correct, 45.0)
    pooled = fit_calibration(raw, correct, 45.0, min_step_share=0.03)
    assert float(plain(0.011)) == pytest.approx(0.5)
    assert float(pooled(0.011)) <= 0.01 and float(pooled(0.0)) == 0.0
    assert float(pooled(0.5)) == pytest.approx(1.0)
    values = pooled(np.linspace(0, 1, 101))
    assert np.all(np.diff(values) >= 0)
    # weights count, not sample numbers: the same two views weighing 50 each are a step
    heavy = fit_calibration(raw, correct, 45.0, np.r_[np.ones(100), 50.0, 50.0, np.ones(100)], min_step_share=0.03)
    assert float(heavy(0.011)) == pytest.approx(0.5)


def test_the_curve_never_lifts_a_raw_confidence_near_zero_above_its_negatives():
    """Whatever the in-map views do just above 0, raw confidences where the negatives lie map
    to <= 0.1 once the step rests on enough weight."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        negatives = np.where(rng.uniform(size=60) < 0.9, 0.0, rng.uniform(0.0, 0.05, 60))
        inside = rng.uniform(0.0, 1.0, 80)
        raw = np.r_[negatives, inside]
        correct = np.r_[np.zeros(60, bool), rng.uniform(size=80) < 0.3 + 0.7 * inside]
        cal = fit_calibration(raw, correct, 45.0, np.r_[np.full(60, 80 / 60), np.ones(80)], min_step_share=0.05)
        assert float(cal(0.0)) == 0.0 and float(cal(1e-4)) <= 0.1
