import math

import numpy as np
import pytest

from viscompass.evaluation.metrics import (
    expected_calibration_error,
    facing_opponent_half,
    heading_errors_deg,
    reliability_bins,
    roc_auc,
    score,
)


def test_heading_errors_wrap_and_no_answer():
    np.testing.assert_allclose(
        heading_errors_deg([350.0, 10.0, np.nan, 180.0], [10.0, 350.0, 0.0, 0.0]), [20.0, 20.0, 180.0, 180.0]
    )


def test_facing_opponent_half():
    np.testing.assert_array_equal(facing_opponent_half([0.0, 89.9, 90.0, 270.1, 180.0]), [True, True, False, True, False])


def test_confusion_counts_on_hand_made_predictions():
    #           correct+conf  wrong+conf  wrong+low  correct+low  none   correct at the window edge
    predicted = [10.0, 100.0, 200.0, 350.0, None, 45.0]
    confidence = [0.9, 0.7, 0.2, 0.1, 0.0, 0.5]
    truth = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    s = score(predicted, confidence, truth, threshold=0.5, window_deg=45.0)
    assert (s.tp, s.fp, s.tn, s.fn) == (2, 1, 2, 1)
    assert s.tp_share == pytest.approx(2 / 6) and s.fp_share == pytest.approx(1 / 6)
    assert s.answered == 5
    # correct = [T, F, F, T, F, T] with scores [.9, .7, .2, .1, 0, .5]:
    # positive/negative pairs ranked right: (.9 > .7, .2, 0) 3, (.1 > 0) 1, (.5 > .2, 0) 2 -> 6 of 9
    assert s.roc_auc == pytest.approx(6 / 9)
    assert s.median_error_deg == pytest.approx(np.median([10, 100, 160, 10, 180, 45]))
    assert s.within_10 == pytest.approx(2 / 6) and s.within_45 == pytest.approx(3 / 6)


def test_auc_perfect_inverted_and_undefined():
    assert roc_auc([0.9, 0.8, 0.1], [True, True, False]) == 1.0
    assert roc_auc([0.1, 0.2, 0.9], [True, True, False]) == 0.0
    assert math.isnan(roc_auc([0.5, 0.6], [True, True]))


def test_field_side_accuracy_and_brier():
    # truths: opponent half, own half, opponent half; p(opp) 0.9 right, 0.8 wrong, 0.5 undecided
    s = score([0.0, 180.0, 10.0], [1, 1, 1], [0.0, 180.0, 10.0], p_opponent_half=[0.9, 0.8, 0.5])
    assert s.field_side_accuracy == pytest.approx((1 + 0 + 0.5) / 3)
    assert s.field_side_brier == pytest.approx((0.01 + 0.64 + 0.25) / 3)


def test_reliability_bins_and_ece():
    conf = [0.05, 0.05, 0.95, 0.95]
    correct = [0, 0, 1, 0]
    mean_conf, acc, count = reliability_bins(conf, correct, bins=10)
    assert count[0] == 2 and count[9] == 2
    assert acc[0] == 0.0 and acc[9] == 0.5
    assert expected_calibration_error(conf, correct) == pytest.approx((2 * 0.05 + 2 * 0.45) / 4)


def test_operating_points():
    from viscompass.evaluation.metrics import operating_points

    points = operating_points([True, True, False, False], [0.95, 0.6, 0.85, 0.2], thresholds=(0.5, 0.9))
    assert points == [
        {"threshold": 0.5, "tp_share": 0.5, "fp_share": 0.25},
        {"threshold": 0.9, "tp_share": 0.25, "fp_share": 0.0},
    ]


def test_equal_count_reliability_bins():
    conf = [0.1, 0.2, 0.9, 0.95, 0.97, 0.99]
    mean_conf, acc, count = reliability_bins(conf, [0, 1, 1, 1, 0, 1], bins=3, equal_count=True)
    np.testing.assert_array_equal(count, [2, 2, 2])
    np.testing.assert_allclose(mean_conf, [0.15, 0.925, 0.98])
    np.testing.assert_allclose(acc, [0.5, 1.0, 0.5])
