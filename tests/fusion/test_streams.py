import math

import pytest

from viscompass.fusion import Fix, RateSample, YawSample, output_grid, run_fusion

DEG = math.pi / 180


def test_relative_yaw_rows_become_increments_and_gaps_are_uncertain():
    fixes = [Fix(0.0, 1.0, 0.9, 1 * DEG)]
    relative = [YawSample(0.1 * k, 2 * DEG * k) for k in range(11)]
    beliefs = run_fusion(fixes, relative, output_times=[1.0])
    assert math.degrees(beliefs[0].heading - 1.0) == pytest.approx(20.0, abs=0.1)
    gap = [YawSample(0.0, 0.0), YawSample(0.2, 0.0, 0.0), YawSample(0.4, 10 * DEG)]
    wide = run_fusion(fixes, gap, output_times=[0.4])[0]
    assert math.degrees(wide.std) > 10.0  # the increment across a short gap is not trusted
    long_gap = [YawSample(0.0, 0.0), YawSample(0.5, 0.0, 0.0), YawSample(1.5, 10 * DEG)]
    lost = run_fusion(fixes, long_gap, output_times=[1.5])[0]
    assert abs(math.degrees(lost.heading - 1.0)) < 2.0  # across a long loss no increment is taken...
    assert math.degrees(lost.std) > 5.0  # ...and the heading walked meanwhile


def test_a_long_tracker_loss_while_turning_is_bridged_by_the_fixes():
    """Fixes at 10 Hz; the relative tracker is lost from 5 to 15 s while the robot turns by 120
    degrees, then re-anchors (its yaw continues from the held value)."""
    fixes, rel = [], []
    truth = lambda t: 0.0 if t < 5 else (120.0 if t >= 15 else 12.0 * (t - 5))  # noqa: E731
    for k in range(300):
        t = k * 0.1
        fixes.append(Fix(t, math.radians(truth(t)), 0.8, 3 * DEG))
        rel.append(YawSample(t, math.nan if 5 <= t < 15 else 0.0, 0.0 if 5 <= t < 15 else 1.0))
    beliefs = run_fusion(fixes, rel)
    for t in (10.0, 14.9, 16.0, 29.9):
        b = beliefs[int(round(t * 10))]
        assert abs(math.degrees(math.remainder(b.heading - math.radians(truth(t)), 2 * math.pi))) < 5.0, t
        assert b.flip_probability < 0.05


def test_default_output_is_one_belief_per_fix_and_gyro_moves_it():
    fixes = [Fix(0.0, 0.0, 0.9, DEG), Fix(2.0, 20 * DEG, 0.9, DEG)]
    gyro = [RateSample(k * 0.01, 10 * DEG) for k in range(201)]
    beliefs = run_fusion(fixes, gyro=gyro)
    assert [b.t for b in beliefs] == [0.0, 2.0]
    assert math.degrees(beliefs[1].heading) == pytest.approx(20.0, abs=0.3)


def test_a_signalled_fall_forgets_the_heading():
    fixes = [Fix(0.2 * k, 1.0, 0.9, DEG) for k in range(10)]
    beliefs = run_fusion(fixes, falls=[2.0], output_times=[1.8, 2.0])
    assert beliefs[0].flip_probability < 0.01 and beliefs[1].flip_probability > 0.4


def test_output_grid():
    assert output_grid(0.0, 1.0, 4.0) == pytest.approx([0.0, 0.25, 0.5, 0.75, 1.0])
