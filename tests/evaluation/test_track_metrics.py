import numpy as np
import pytest

from viscompass.errors import DatasetError
from viscompass.evaluation.track_metrics import compare, metrics_table, track_metrics
from viscompass.io.yaw_csv import YawSeries


def series(frames, t, yaw, conf=None):
    return YawSeries(
        np.asarray(frames), np.asarray(t, float), np.asarray(yaw, float), None if conf is None else np.asarray(conf, float)
    )


def test_linear_drift_is_measured_exactly():
    t = np.arange(0, 61, 1.0)
    truth = series(range(61), t, 10 * np.sin(t))
    pred = series(range(61), t, 10 * np.sin(t) + 0.05 * t, np.ones(61))  # 3 degrees per minute
    m = track_metrics(compare(pred, truth))
    assert m.drift_deg_per_min == pytest.approx(3.0)
    assert m.mean_deg == pytest.approx(1.5) and m.max_abs_deg == pytest.approx(3.0)
    assert m.mean_abs_deg == pytest.approx(1.5) and m.rms_deg == pytest.approx(np.sqrt(np.mean((0.05 * t) ** 2)))
    assert m.frames == 61 and m.lost_frames == 0 and "drift" in metrics_table(m)


def test_frames_are_joined_and_a_wrapped_truth_is_unwrapped():
    truth = series([0, 1, 2, 3], [0, 1, 2, 3], [350.0, 355.0, 0.0, 5.0])
    pred = series([1, 2, 3], [1, 2, 3], [0.0, 5.0, 10.0], [1, 0, 1])
    c = compare(pred, truth)
    np.testing.assert_allclose(c.error, 0.0, atol=1e-9)
    m = track_metrics(c)
    assert m.missing_frames == 1 and m.lost_frames == 1


def test_no_common_frames_is_an_error():
    with pytest.raises(DatasetError, match="share fewer than 2"):
        compare(series([0, 1], [0, 1], [0, 0]), series([5, 6], [0, 1], [0, 0]))
