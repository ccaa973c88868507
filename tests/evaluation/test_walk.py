"""The fusion filter end to end on a short rendered walk through the hall with a fall."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viscompass.absolute import AbsoluteCompass, CompassSettings
from viscompass.camera import CameraModel
from viscompass.evaluation.walk import compass_fixes, evaluate_walk, hall_map, wrapped_error_deg
from viscompass.synthetic.hall import WalkSpec, plan_walk, render_walk
from viscompass.synthetic.hall.scene import FIVE_MAP_POSITIONS, HallScene


def test_walk_truth_and_gyro():
    walk = plan_walk(WalkSpec(seconds=40.0, fall_at=20.0, fall_turn_deg=150.0, seed=1))
    assert walk.frame_t.size == 40 * 5 + 1 - 15  # 5 Hz, none of the 3 s on the floor
    assert np.all(np.abs(walk.x) <= 4.5) and np.all(np.abs(walk.y) <= 3.0)
    integrated = walk.heading[0] + np.cumsum(walk.gyro[1:] * 0.01)
    drift = math.degrees(integrated[-1] - walk.heading[-1])
    # the fall's 150 degrees are unseen; the bias adds 5 deg/min x 40 s
    assert drift == pytest.approx(-150.0 + 5.0 * 40 / 60, abs=1.0)


@pytest.fixture(scope="module")
def walk_result():
    camera = CameraModel.from_fov(320, 240, 70.0)
    scene = HallScene(seed=2)
    fmap = hall_map(scene, camera, FIVE_MAP_POSITIONS, headings=12)
    walk = plan_walk(WalkSpec(seconds=24.0, fall_at=12.0, fall_turn_deg=170.0, seed=2))
    compass = AbsoluteCompass(fmap, CompassSettings(calibrated=False), camera=camera)
    return walk, evaluate_walk(walk, compass_fixes(compass, render_walk(scene, camera, walk, seed=2)))


def test_fused_heading_beats_both_sources_and_recovers_after_the_fall(walk_result):
    walk, result = walk_result
    assert result.fused.confident_wrong_half == 0
    assert result.fused.median_deg < 1.0
    assert result.fused.recovery_s is not None and result.fused.recovery_s <= 3.0
    assert result.gyro.median_deg > 10 * result.fused.median_deg  # the fall's turn is unseen by the gyro
    assert result.fused.p90_deg <= result.compass.p90_deg + 0.5
    after = result.times > walk.stand_t + 3.0
    assert np.all(wrapped_error_deg(result.fused_heading[after], result.truth[after]) < 10.0)
