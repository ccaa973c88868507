import math

import pytest

from viscompass.fusion.streams import Fix, RateSample, YawSample, output_grid, run_fusion

DEG = math.pi / 180


def test_relative_yaw_rows_become_increments_and_gaps_are_uncertain():
    fixes = [Fix(0.0, 1.0, 0.9, 1 * DEG)]
    relative = [YawSample(0.1 * k, 2 * DEG * k) for k in range(11)]
    beliefs = run_fusion(fixes, relative, output_times=[1.0])
    assert math.degrees(beliefs[0].heading - 1.0) == pytest.approx(20.0, abs=0.1)
    gap = [YawSample(0.0, 0.0), YawSample(0.5, 0.0, 0.0), YawSample(1.0, 10 * DEG)]
    wide = run_fusion(fixes, gap, output_times=[1.0])[0]
    assert math.degrees(wide.std) > 10.0  # the increment across the gap is not trusted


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
