"""The learning map: guarded, bounded, aging, and useful where the map was not recorded."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viscompass.absolute import CompassSettings, LearningCompass, LearningSettings
from viscompass.camera import CameraModel
from viscompass.evaluation.walk import hall_map
from viscompass.synthetic.hall import HallScene

DEG = math.pi / 180


@pytest.fixture(scope="module")
def hall():
    camera = CameraModel.from_fov(320, 240, 70.0)
    scene = HallScene(seed=4)
    return scene, camera, hall_map(scene, camera, [(0.0, 0.0)], headings=12)


def test_nothing_is_learned_from_a_doubtful_or_disagreeing_heading(hall):
    scene, camera, fmap = hall
    learner = LearningCompass(fmap, CompassSettings(calibrated=False), camera=camera)
    p = learner.predict(scene.render(camera, 0.0, 0.0, 0.3), t=0.0)
    assert p.heading is not None and abs(math.degrees(p.heading) - math.degrees(0.3)) < 3
    assert learner.learn(0.0, 0.3, heading_std=5 * DEG, flip_probability=0.0) == 0  # fused not sure
    assert learner.learn(0.0, 0.3, heading_std=1 * DEG, flip_probability=0.2) == 0  # other half alive
    assert learner.learn(0.0, 0.3 + math.pi, heading_std=1 * DEG, flip_probability=0.0) == 0  # compass disagrees
    assert learner.refused_frames == 3 and len(learner.learned) == 0
    detections = learner._last[0]
    added = learner.learn(0.0, 0.3, heading_std=1 * DEG, flip_probability=0.0)
    assert 0 < added <= learner.settings.max_per_frame
    expected = np.sort(np.mod(0.3 + detections.bearings, 2 * math.pi))
    assert np.all(np.isin(np.round(learner.learned.world_bearings, 9), np.round(expected, 9)))  # heading + image bearing


def test_learned_features_carry_the_fused_bearing_and_help_away_from_the_map(hall):
    scene, camera, fmap = hall
    settings = LearningSettings(rebuild_every=1)
    learner = LearningCompass(fmap, CompassSettings(calibrated=False), camera=camera, settings=settings)
    x, y = 3.5, 2.0  # a corner of the field: strong parallax against the centre map
    headings = [0.2, 0.9, 1.6, 2.3]
    for k, h in enumerate(headings):  # learn with the true (fused) heading
        learner.predict(scene.render(camera, x, y, h), t=float(k))
        learner.learn(float(k), h, 0.5 * DEG, 0.0)
    assert len(learner.learned) > 0
    before = learner.added_total
    test = scene.render(camera, x + 0.1, y, 0.95)
    plain = LearningCompass(fmap, CompassSettings(calibrated=False), camera=camera).predict(test, 10.0)
    learned = learner.predict(test, 10.0)
    assert learned.heading is not None
    err = lambda p: abs(math.degrees((p.heading - 0.95 + math.pi) % (2 * math.pi) - math.pi))  # noqa: E731
    assert err(learned) < 0.5 * err(plain)  # measured: 4.8 degrees without learning, 1.0 with
    assert learned.estimate.matches > plain.estimate.matches
    assert learner.added_total == before


def test_the_learned_set_is_bounded_and_ages(hall):
    scene, camera, fmap = hall
    settings = LearningSettings(max_learned=100, max_per_frame=80, max_age=5.0, rebuild_every=1)
    learner = LearningCompass(fmap, CompassSettings(calibrated=False), camera=camera, settings=settings)
    for k in range(3):
        learner.predict(scene.render(camera, 0.0, 0.0, 0.3 + 0.5 * k), t=float(k))
        learner.learn(float(k), 0.3 + 0.5 * k, 0.5 * DEG, 0.0)
        assert len(learner.learned) <= 100
    learner.rebuild(100.0)  # nothing matched for far longer than max_age
    assert len(learner.learned) == 0
    assert len(learner.current_map()) == len(fmap)


def test_aging_goes_on_while_learning_is_refused_and_a_frame_is_learned_once(hall):
    scene, camera, fmap = hall
    settings = LearningSettings(max_age=5.0, rebuild_every=2)
    learner = LearningCompass(fmap, CompassSettings(calibrated=False), camera=camera, settings=settings)
    learner.predict(scene.render(camera, 0.0, 0.0, 0.3), t=0.0)
    assert learner.learn(0.0, 0.3, 0.5 * DEG, 0.0) > 0
    assert learner.learn(0.0, 0.3, 0.5 * DEG, 0.0) == 0  # the same frame again: nothing more
    for k in range(1, 5):  # 20 s of refused frames (the fused heading is doubtful)
        learner.predict(scene.render(camera, 0.0, 0.0, 2.0), t=5.0 * k)
        learner.learn(5.0 * k, 2.0, 10 * DEG, 0.3)
    assert len(learner.learned) == 0  # never matched again within 5 s: aged out
