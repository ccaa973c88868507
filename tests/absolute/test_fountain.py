"""Real photographs with parallax: fountain-P11 (4 map positions, 7 test views between them)."""

import math

import numpy as np

from tests.support.datasets import shared
from viscompass.absolute.compaction import compact_map
from viscompass.absolute.compass import AbsoluteCompass
from viscompass.absolute.feature_map import MapView, build_feature_map
from viscompass.absolute.landmarks import with_landmarks
from viscompass.camera import CameraModel
from viscompass.features import create_detector
from viscompass.images import read_image
from viscompass.io.dataset import load_dataset


def test_landmarks_remove_the_parallax_and_bearing_answers_admit_it():
    maps, tests = load_dataset(shared("fountain-P11", "map")), load_dataset(shared("fountain-P11", "test"))
    camera = CameraModel.from_camera_info(maps.camera_file)
    views = [MapView(e.file, math.radians(e.heading_deg), (lambda p=e.path: read_image(p)), e.x, e.y) for e in maps.entries]
    fmap = with_landmarks(compact_map(build_feature_map(views, create_detector("orb", 1000), camera)))
    compass = AbsoluteCompass(fmap)
    errors, poses = [], 0
    for e in tests.entries:
        p = compass.predict(read_image(e.path))
        error = abs(math.remainder(math.radians(e.heading_deg) - p.heading, 2 * math.pi))
        errors.append(math.degrees(error))
        if p.method == "pose":
            poses += 1
            assert math.dist(p.position, (e.x, e.y)) < 0.3 and error < math.radians(2.0)
        else:  # the votes agree with each other but are all shifted by the translation: say so
            assert p.method == "bearing" and p.estimate.heading_std > math.radians(10.0)
    assert poses >= 3
    assert float(np.median(errors)) < 6.0  # bearing votes alone: about 11 degrees
