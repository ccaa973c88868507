"""Multi-position maps in the rendered hall: landmarks, pose from landmarks, the CLI around it;
real photographs with parallax: fountain-P11 (4 map positions, 7 test views between them)."""

import csv
import io
import math

import numpy as np
import pytest

import viscompass.absolute.compass as compass_module
from tests.support.datasets import shared
from viscompass.absolute import AbsoluteCompass, CompassSettings, MapView, build_feature_map, compact_map
from viscompass.absolute.compass import Stage, mount_agrees
from viscompass.absolute.estimators import HeadingEstimate
from viscompass.absolute.landmarks import with_landmarks
from viscompass.absolute.mapfile import map_from_bytes, map_to_bytes, save_map
from viscompass.camera import CameraModel, CameraMount
from viscompass.cli import main
from viscompass.features import create_detector
from viscompass.geometry import angle_diff
from viscompass.images import read_image
from viscompass.io import load_dataset
from viscompass.synthetic.hall.scene import FIVE_MAP_POSITIONS, HallScene, random_game_conditions


@pytest.fixture(scope="module")
def hall():
    return HallScene(seed=0), CameraModel.from_fov(320, 240, 70.0)


@pytest.fixture(scope="module")
def five_position_map(hall):
    scene, camera = hall
    views = [
        MapView(
            f"{x}_{y}_{k}",
            math.radians(30.0 * k),
            (lambda x=x, y=y, h=math.radians(30.0 * k): scene.render(camera, x, y, h)),
            x,
            y,
        )
        for (x, y) in FIVE_MAP_POSITIONS
        for k in range(12)
    ]
    return with_landmarks(compact_map(build_feature_map(views, create_detector("orb", 800), camera)))


@pytest.fixture(scope="module")
def compass(five_position_map):
    """The compass over the five-position map with the given settings, made once per settings:
    each builds a descriptor index of the map's ~40,000 features (~6 s of CPU); predict keeps no state."""
    made: dict[CompassSettings, AbsoluteCompass] = {}

    def get(**settings) -> AbsoluteCompass:
        key = CompassSettings(**settings)
        if key not in made:
            made[key] = AbsoluteCompass(five_position_map, key)
        return made[key]

    return get


def test_landmarks_are_triangulated_inside_the_hall(five_position_map):
    table = five_position_map.landmarks
    assert len(table) > 100
    inside = (np.abs(table.xy[:, 0]) < 11.5) & (np.abs(table.xy[:, 1]) < 8.5)  # the hall's walls
    assert inside.mean() > 0.98  # a few far wall points triangulate poorly (their sigma says so)
    summary = five_position_map.landmark_summary()
    assert summary["median_position_sigma_m"] < 0.5
    assert summary["features_on_landmarks"] + summary["bearing_only_features"] == len(five_position_map)


def test_map_file_keeps_the_landmarks(five_position_map):
    loaded = map_from_bytes(map_to_bytes(five_position_map))
    np.testing.assert_array_equal(loaded.landmarks.ids, five_position_map.landmarks.ids)
    np.testing.assert_array_equal(loaded.landmarks.xy, five_position_map.landmarks.xy)


@pytest.mark.parametrize("x, y, heading_deg", [(1.0, -0.5, 30.0), (-2.0, 1.0, 150.0), (2.5, -1.0, 250.0), (-1.0, 1.5, 120.0)])
def test_pose_from_landmarks_away_from_the_recording_positions(hall, compass, x, y, heading_deg):
    scene, camera = hall
    image = scene.render(camera, x, y, math.radians(heading_deg))
    for use_points3d, method in ((True, "pose3d"), (False, "pose")):  # the 3-D pose, and the planar one
        p = compass(use_points3d=use_points3d).predict(image)
        assert p.method == method
        assert math.dist(p.position, (x, y)) < 0.5
        assert abs(math.degrees(float(angle_diff(p.heading, math.radians(heading_deg))))) < 2.0
        assert p.position_sigma is not None and p.position_sigma < 1.0
    bearing_only = compass(use_landmarks=False).predict(image)
    assert bearing_only.method == "bearing" and bearing_only.position is None


def test_random_views_over_the_field_end_to_end(hall, compass):
    """The issue's protocol in small: random positions over the whole field, uniformly random
    headings, game conditions; the landmark pose against the bearing votes and the seed's."""
    scene, camera = hall
    rng = np.random.default_rng(0)
    compasses = {
        "default": compass(),
        "bearing": compass(use_landmarks=False),
        "seed": compass(estimator="seed"),
    }
    errors: dict[str, list[float]] = {name: [] for name in compasses}
    position_errors = []
    for _ in range(60):
        x, y, h = rng.uniform(-4.5, 4.5), rng.uniform(-3.0, 3.0), rng.uniform(0.0, 2 * math.pi)
        image = scene.render(camera, x, y, h, random_game_conditions(rng, scene.config), rng)
        for name, compass in compasses.items():
            p = compass.predict(image)
            errors[name].append(180.0 if p.heading is None else abs(math.degrees(float(angle_diff(p.heading, h)))))
            if name == "default" and p.position is not None:
                position_errors.append(math.dist(p.position, (x, y)))
    median = {name: float(np.median(e)) for name, e in errors.items()}
    assert median["default"] < 1.0 and median["default"] < median["bearing"] / 5 and median["default"] < median["seed"] / 5
    assert np.mean(np.array(errors["default"]) <= 45.0) >= 0.9  # no answer counts as a miss
    assert len(position_errors) >= 45 and float(np.median(position_errors)) < 0.3


def test_a_wrong_pose_is_not_confident(hall, compass):
    """Near the goal line facing the near boards (few landmarks, poor geometry)."""
    scene, camera = hall
    p = compass().predict(scene.render(camera, -3.5, 2.0, math.radians(200.0)))
    error = abs(math.degrees(float(angle_diff(p.heading, math.radians(200.0)))))
    assert error < 2.0 or p.confidence < 0.2


@pytest.mark.parametrize("x, y, heading_deg", [(-3.5, -3.0, 120.0), (3.5, -1.0, 20.0), (3.5, -2.0, 40.0), (4.5, -3.0, 100.0)])
def test_a_weak_view_is_matched_again_with_a_looser_ratio_test(hall, compass, monkeypatch, x, y, heading_deg):
    """On the goal and touch lines the near boards and goals match badly across recording
    positions: the first matches give only a weak bearing answer; matched again with the ratio
    test loosened, the view has a pose."""
    scene, camera = hall
    image = scene.render(camera, x, y, math.radians(heading_deg))
    p = compass().predict(image)
    assert p.method in ("pose3d", "pose")
    assert abs(math.degrees(float(angle_diff(p.heading, math.radians(heading_deg))))) < 2.0
    monkeypatch.setattr(compass_module, "WEAK_CONFIDENCE", 0.0)  # no second try
    first = compass().predict(image)
    assert first.method == "bearing" and first.raw_confidence < 0.1 < p.raw_confidence
    assert len(p.votes) > len(first.votes)


def test_only_a_more_confident_pose_replaces_a_weak_answer(hall, compass, monkeypatch):
    """The second try's bearing votes are not taken, however confident: a looser ratio test lets
    in wrong matches whose chance agreement the votes would count as evidence. Without matches on
    4 more landmarks there is no second try."""
    scene, camera = hall
    c = compass()
    on = np.flatnonzero(c.map.landmarks.ids >= 0)[:6]  # map rows (none masked) on landmarks
    assert c._new_landmarks(np.repeat(on, 2)) == np.unique(c.map.landmarks.ids[on]).size > 0
    assert compass(use_landmarks=False)._new_landmarks(on) == 0
    weak = HeadingEstimate(1.0, 0.05, 40, 3.0, 2.0, 0.5, "default")
    stronger = HeadingEstimate(2.0, 0.5, 60, 9.0, 0.1, 0.5, "default")
    nothing = (np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0))
    cases = (("bearing", 9, False), ("pose", 9, True), ("pose3d", 9, True), ("pose", 3, False))
    for second_method, new_landmarks, taken in cases:  # 3 new landmarks: no second try
        second = Stage(stronger, (1.0, 1.0), np.eye(2), second_method, *nothing)
        stages = iter([Stage(weak, None, None, "bearing", *nothing), second])
        monkeypatch.setattr(c, "_estimate", lambda *args, stages=stages: next(stages))
        monkeypatch.setattr(c, "_new_landmarks", lambda matched, n=new_landmarks: n)
        p = c.predict(scene.render(camera, 0.0, 0.0, 0.0))
        assert (p.method, p.raw_confidence) == ((second_method, 0.5) if taken else ("bearing", 0.05))
    bearing, pose = Stage(weak, None, None, "bearing", *nothing), Stage(weak, (1.0, 1.0), np.eye(2), "pose", *nothing)
    assert compass()._retries(bearing) and not compass()._retries(pose)  # a weak pose stays as it is
    assert not compass(use_landmarks=False)._retries(bearing)  # one recording position: no pose to hope for
    assert not compass(estimator="seed")._retries(bearing) and not compass(ratio=0.98)._retries(bearing)
    assert not compass()._retries(Stage(stronger, None, None, "bearing", *nothing))


def test_position_prior_is_used(hall, compass):
    scene, camera = hall
    image = scene.render(camera, 2.0, 1.0, math.radians(80.0))
    for use_points3d, method in ((True, "pose3d"), (False, "pose")):
        p = compass(use_points3d=use_points3d).predict(image, position_prior=(2.0, 1.0, 0.2))
        assert p.method == method and math.dist(p.position, (2.0, 1.0)) < 0.3


def test_cli_predict_adds_position_columns_and_map_info_shows_landmarks(hall, five_position_map, tmp_path, capsys):
    import cv2

    scene, camera = hall
    path = tmp_path / "five.vcmap"
    save_map(five_position_map, path)
    assert main(["map", "info", str(path)]) == 0
    assert "landmarks:   " in capsys.readouterr().out
    image_path = tmp_path / "view.png"
    cv2.imwrite(str(image_path), scene.render(camera, -1.0, 1.5, math.radians(120.0)))
    assert main(["-q", "predict", "--map", str(path), str(image_path), "--position=-1,1.5,0.5"]) == 0
    row = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))[0]
    assert list(row)[:7] == ["file", "heading_deg", "confidence", "matches", "x", "y", "pos_sigma"]
    assert math.dist((float(row["x"]), float(row["y"])), (-1.0, 1.5)) < 0.5
    with pytest.raises(SystemExit) as stop:  # argparse refuses a zero sigma
        main(["predict", "--map", str(path), str(image_path), "--position", "1,2,0"])
    assert stop.value.code == 2


def test_the_node_feeds_a_localisation_estimate_to_the_pose_solution(hall, compass):
    """ros-node --prior-topic: the newest PoseWithCovarianceStamped becomes the compass's prior."""
    from tests.support.messages import image_message_of, prior_msg
    from viscompass.ros import CompassNode, MapHeadingSource, NodeParams

    scene, camera = hall
    image = scene.render(camera, 2.0, 1.0, math.radians(80.0))
    prior, frame = prior_msg(2.0, 1.0, 0.2**2, stamp=(12, 0)), image_message_of(image, (12, 0))
    node = CompassNode(MapHeadingSource(compass()), NodeParams(position_prior_topic="/amcl_pose"))
    node.position_prior(prior)
    node.offer(frame)
    out = node.process(node.take(0.0))
    assert node.stats.prior_used == 1 and out.reading.method == "pose3d"
    assert math.dist(out.reading.position, (2.0, 1.0)) < 0.3
    assert abs(math.degrees(float(angle_diff(out.reading.angle, math.radians(80.0))))) < 2.0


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
        if p.method in ("pose", "pose3d"):
            poses += 1
            assert p.position_sigma is not None and math.dist(p.position, (e.x, e.y)) < max(0.3, 2 * p.position_sigma)
            assert error < math.radians(3.0) and error <= 2 * p.estimate.heading_std
        else:  # the votes agree with each other but are all shifted by the translation: say so
            assert p.method == "bearing" and p.estimate.heading_std > math.radians(10.0)
    # the map's 3-D points need its rays' misfit (no attitude recorded) as their noise
    # (pose3d.ray_scale): with 1 px only 3 views were posed and the median was 3.7 degrees
    assert poses >= 5
    assert float(np.median(errors)) < 2.0  # bearing votes alone: about 11 degrees


def test_a_tilted_view_without_its_attitude_is_solved_in_six_degrees_of_freedom(hall, five_position_map):
    """A camera pitched 6 degrees down and rolled 3, not told so: the pose with the attitude free
    finds the tilt and the heading; assuming the mount's level attitude biases the heading."""
    scene, camera = hall
    tilted = camera.with_mount(CameraMount(pitch=math.radians(6.0), roll=math.radians(3.0)))
    x, y, h = 1.0, -0.5, math.radians(30.0)
    image = scene.render(tilted, x, y, h)
    free = AbsoluteCompass(five_position_map).predict(image)
    assert free.method == "pose3d" and math.dist(free.position, (x, y)) < 0.3
    error = abs(float(angle_diff(free.heading, h)))
    assert math.degrees(error) < 1.0 and error <= 2 * free.estimate.heading_std
    level = AbsoluteCompass(five_position_map, CompassSettings(use_pose6d=False)).predict(image)
    assert abs(float(angle_diff(level.heading, h))) > error
    told = AbsoluteCompass(five_position_map).predict(image, attitude=(math.radians(6.0), math.radians(3.0)))
    assert told.method == "pose3d" and abs(math.degrees(float(angle_diff(told.heading, h)))) < 1.0


def test_a_view_at_the_mount_attitude_skips_the_six_dof_solve(hall, compass, monkeypatch):
    """Without its attitude, a level view's one-step tilt check keeps the gravity-aware pose
    (the answer the 6-DOF solve would hand back to) and never runs the 6-DOF solve; a view
    tilted 6.7 degrees goes to it without trying the gravity-aware pose."""
    scene, camera = hall
    calls, level_calls = [], []
    solve, solve_level = compass_module.solve_pose6d, compass_module.solve_pose3d
    monkeypatch.setattr(compass_module, "solve_pose6d", lambda *a, **k: calls.append(1) or solve(*a, **k))
    monkeypatch.setattr(compass_module, "solve_pose3d", lambda *a, **k: level_calls.append(1) or solve_level(*a, **k))
    x, y, h = 1.0, -0.5, math.radians(30.0)
    level_image = scene.render(camera, x, y, h)
    free, level = compass().predict(level_image), compass(use_pose6d=False).predict(level_image)
    assert free.method == "pose3d" and not calls
    assert free.heading == level.heading and free.estimate.heading_std == level.estimate.heading_std
    assert abs(math.degrees(float(angle_diff(free.heading, h)))) < 1.0
    tilted = scene.render(camera.with_mount(CameraMount(pitch=math.radians(6.0), roll=math.radians(3.0))), x, y, h)
    level_calls.clear()
    assert compass().predict(tilted).method == "pose3d" and len(calls) == 1
    assert not level_calls  # its RANSAC tilt is past RANSAC_LEVEL: the 6-DOF refinement at once


def test_an_implausible_tilt_falls_back_to_the_planar_pose(hall, five_position_map, monkeypatch):
    scene, camera = hall
    tilted = camera.with_mount(CameraMount(pitch=math.radians(6.0), roll=math.radians(3.0)))
    image = scene.render(tilted, 1.0, -0.5, math.radians(30.0))
    monkeypatch.setattr(compass_module, "MAX_TILT_CHANGE", math.radians(2.0))  # 6.7 degrees is now too much
    p = AbsoluteCompass(five_position_map).predict(image)
    assert p.method in ("pose", "bearing")


def test_mount_agrees_within_two_sigma_or_half_a_degree():
    cov = np.diag([math.radians(1.0) ** 2] * 2)
    assert mount_agrees(np.radians([0.3, 0.2]), np.diag([1e-12, 1e-12]))
    assert mount_agrees(np.radians([1.5, 0.0]), cov)
    assert not mount_agrees(np.radians([2.5, 0.0]), cov)
