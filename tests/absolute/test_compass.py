"""End to end: views rendered from real 360-degree photographs at known headings."""

import math

import cv2
import numpy as np
import pytest

from tests.support.datasets import shared
from tests.support.maps import make_map
from viscompass.absolute import HeadingEstimate, compact_map
from viscompass.absolute.compass import AbsoluteCompass, CompassSettings, pose_beats_votes
from viscompass.absolute.planar import Pose
from viscompass.absolute.pose_estimator import VERIFIED_INLIERS, PoseAnswer
from viscompass.camera import CameraModel, CameraMount
from viscompass.errors import ViscompassError
from viscompass.geometry import angle_diff
from viscompass.synthetic.panorama import ViewJitter, random_jitter, render_view

BETWEEN = [22.5 * i + 11.25 for i in range(16)]  # halfway between the map views


@pytest.fixture(scope="module")
def compass(orb_map):
    """The default compass over the 16-view map, made once (its descriptor index costs ~0.8 s of CPU;
    predict keeps no state)."""
    return AbsoluteCompass(orb_map)


def errors_deg(compass, panorama, camera, headings_deg, jitter=None, seed=0):
    rng = np.random.default_rng(seed)
    out, conf = [], []
    for h in headings_deg:
        j = jitter(rng) if jitter else None
        p = compass.predict(render_view(panorama, camera, math.radians(h), j, rng))
        out.append(180.0 if p.heading is None else abs(math.degrees(float(angle_diff(p.heading, math.radians(h))))))
        conf.append(p.confidence)
    return np.array(out), np.array(conf)


def test_default_estimator_is_sub_degree_between_map_views(orb_map, panorama, small_camera):
    compass = AbsoluteCompass(compact_map(orb_map))
    err, conf = errors_deg(compass, panorama, small_camera, BETWEEN)
    assert np.median(err) < 1.0
    assert np.max(err) < 3.0
    assert np.median(conf) > 0.8


def test_default_beats_seed_estimator_by_far(orb_map, compass, panorama, small_camera):
    jitter = lambda rng: random_jitter(rng, tilt_deg=2.0)  # noqa: E731
    default, _ = errors_deg(compass, panorama, small_camera, BETWEEN, jitter)
    seed, _ = errors_deg(AbsoluteCompass(orb_map, CompassSettings(estimator="seed")), panorama, small_camera, BETWEEN, jitter)
    assert np.median(default) < 1.0
    assert np.median(seed) > 10.0 * np.median(default)  # the target ratio


def test_real_panorama_with_distorted_lens_and_tilted_mount():
    """Another real photo (tests only), a lens with plumb_bob distortion and a pitched mount."""
    pano = cv2.imread(str(shared("panoramas", "pannellum-examplepano.jpg")))
    pano = cv2.resize(pano, (2048, 1024), interpolation=cv2.INTER_AREA)
    mount = CameraMount(pitch=math.radians(12.0))
    camera = CameraModel(
        400, 300, (260.0, 0, 201.0, 0, 262.0, 148.0, 0, 0, 1), (-0.28, 0.09, 0.0005, -0.0007, -0.012), "plumb_bob", mount
    )
    fmap = make_map(pano, camera, [22.5 * i for i in range(16)], features=500)
    compass = AbsoluteCompass(fmap)
    err, conf = errors_deg(compass, pano, camera, BETWEEN[::2])
    assert np.median(err) < 1.0
    # The same views read with a camera model that ignores the distortion are clearly worse.
    wrong = CameraModel.from_fov(400, 300, camera.hfov_deg, mount)
    err_wrong, _ = errors_deg(AbsoluteCompass(fmap, camera=wrong), pano, camera, BETWEEN[::2])
    assert np.median(err_wrong) > 1.5 * np.median(err)


def test_prediction_reports_stage_times_and_field_side(compass, panorama, small_camera):
    facing_opponent = compass.predict(render_view(panorama, small_camera, math.radians(10.0)))
    facing_own = compass.predict(render_view(panorama, small_camera, math.radians(190.0)))
    assert facing_opponent.estimate.p_opponent_half > 0.9
    assert facing_own.estimate.p_opponent_half < 0.1
    assert facing_opponent.detect_s > 0 and facing_opponent.match_s > 0 and facing_opponent.estimate_s > 0
    assert len(facing_opponent.points) == facing_opponent.estimate.matches == len(facing_opponent.votes)


def test_image_of_another_scene_gets_low_confidence(compass, small_camera):
    other = cv2.imread(str(shared("panoramas", "pmndrs-warehouse.png")))
    p = compass.predict(render_view(other, small_camera, 1.0))
    assert p.confidence < 0.3


def test_featureless_image_gives_no_answer(compass):
    ramp = np.tile(np.linspace(0, 255, 320).astype(np.uint8), (240, 1))
    p = compass.predict(ramp)
    assert p.heading is None and p.confidence == 0.0 and p.estimate.matches == 0


def test_horizon_mask_drops_features_below_the_horizon(orb_map, panorama, small_camera):
    compass = AbsoluteCompass(orb_map, CompassSettings(min_elevation=math.radians(5.0)))
    image = render_view(panorama, small_camera, math.radians(33.0))
    feats = compass.detect(image).features
    # With a level camera the horizon is the middle row; +5 deg is ~18 px above it.
    assert len(feats) > 0 and feats.points[:, 1].max() < small_camera.height / 2 - 15
    assert compass.index.size == int((orb_map.elevations >= math.radians(5.0)).sum())
    assert abs(math.degrees(float(angle_diff(compass.predict(image).heading, math.radians(33.0))))) < 1.5


def test_user_mask_keeps_features_inside(orb_map, panorama, small_camera):
    mask = np.zeros((240, 320), np.uint8)
    mask[:, 160:] = 255
    compass = AbsoluteCompass(orb_map, mask=mask)
    feats = compass.detect(render_view(panorama, small_camera, 0.5)).features
    assert feats.points[:, 0].min() >= 150


def test_query_image_of_other_size_uses_the_scaled_calibration(compass, panorama, small_camera):
    big = CameraModel.from_fov(640, 480, 70.0)
    p = compass.predict(render_view(panorama, big, math.radians(200.0)))
    assert abs(math.degrees(float(angle_diff(p.heading, math.radians(200.0))))) < 1.5
    with pytest.raises(ViscompassError, match="does not match the camera calibration"):
        compass.predict(np.random.default_rng(0).integers(0, 255, (240, 240), np.uint8))


def test_bad_settings_are_refused():
    with pytest.raises(ViscompassError, match="unknown estimator"):
        CompassSettings(estimator="magic")
    with pytest.raises(ViscompassError, match="ratio"):
        CompassSettings(ratio=1.5)


def test_tilt_jitter_keeps_errors_small(compass, panorama, small_camera):
    jitter = lambda rng: ViewJitter(pitch_deg=float(rng.uniform(-3, 3)), roll_deg=float(rng.uniform(-3, 3)))  # noqa: E731
    err, _ = errors_deg(compass, panorama, small_camera, BETWEEN, jitter, seed=4)
    assert np.median(err) < 1.0


def test_perfectly_symmetric_scene_gives_no_confident_answer(panorama, small_camera):
    """Both halves of the scene identical (an ideal symmetric field): never a confident side."""
    half = panorama[:, : panorama.shape[1] // 2]
    symmetric = np.concatenate([half, half], axis=1)
    fmap = compact_map(make_map(symmetric, small_camera, [22.5 * i for i in range(16)]))
    for estimator in ("default", "seed"):
        compass = AbsoluteCompass(fmap, CompassSettings(estimator=estimator))
        for heading in (10.0, 100.0, 200.0):
            p = compass.predict(render_view(symmetric, small_camera, math.radians(heading)))
            assert p.confidence < 0.1
            assert 0.4 <= p.estimate.p_opponent_half <= 0.6


def test_elevation_weights_ramp():
    from viscompass.absolute.compass import elevation_weights

    w = elevation_weights(np.radians([-10.0, 0.0, 7.5, 15.0, 40.0]), (0.0, 15.0, 0.05))
    np.testing.assert_allclose(w, [0.05, 0.05, 0.5, 1.0, 1.0])
    assert elevation_weights(np.zeros(3), None) is None
    with pytest.raises(ViscompassError, match="elevation prior"):
        elevation_weights(np.zeros(3), (10.0, 0.0, 0.1))


def _pose_answer(heading_deg: float, std_deg: float, inliers: int, confidence: float) -> PoseAnswer:
    cov = np.diag([0.01, 0.01, math.radians(std_deg) ** 2])
    return PoseAnswer(Pose(0.5, 3.0, math.radians(heading_deg), cov, np.ones(inliers, bool)), confidence, inliers)


def _votes(heading_deg: float | None, confidence: float) -> HeadingEstimate:
    if heading_deg is None:
        return HeadingEstimate.none(10, "default")
    return HeadingEstimate(math.radians(heading_deg), confidence, 40, 20.0, math.radians(1.0), 0.5, "default")


def test_pose_replaces_votes_unless_near_degenerate_or_outvoted():
    votes = _votes(150.0, 0.9)
    assert pose_beats_votes(_pose_answer(200.0, 1.0, VERIFIED_INLIERS, 0.3), votes)  # verified: parallax-free
    assert not pose_beats_votes(_pose_answer(200.0, 1.0, VERIFIED_INLIERS - 1, 0.3), votes)  # unverified, disagrees
    assert pose_beats_votes(_pose_answer(160.0, 1.0, VERIFIED_INLIERS - 1, 0.3), votes)  # unverified but agrees
    assert not pose_beats_votes(_pose_answer(150.0, 8.0, 20, 0.5), votes)  # landmarks in a narrow cone
    assert pose_beats_votes(_pose_answer(150.0, 30.0, 3, 0.0), _votes(None, 0.0))  # no votes at all


def test_views_of_other_scenes_and_noise_get_raw_confidence_near_zero(orb_map, small_camera):
    """Chance matches of another scene agree no more than chance allows (estimators.chance_peak),
    and one patch found at several pyramid levels counts once (colocation_weights)."""
    from viscompass.synthetic.other_scenes import noise_views

    compass = AbsoluteCompass(orb_map, CompassSettings(calibrated=False))
    images = [v.image for v in noise_views(small_camera, 4, np.random.default_rng(2))]
    for name in ("pmndrs-warehouse.png", "pmndrs-forest.png", "blender-city.png", "pmndrs-lobby.png"):
        other = cv2.imread(str(shared("panoramas", name)))
        images += [render_view(other, small_camera, h) for h in (0.5, 2.5, 4.5)]
    confidences = [compass.predict(image).confidence for image in images]
    # one view of pmndrs-forest (5 of its 6 matches agree with each other) reaches 0.31
    assert np.mean(np.array(confidences) <= 0.1) >= 0.9, [round(c, 2) for c in confidences]


def test_colocated_detections_count_once():
    from viscompass.absolute.compass import colocation_weights, detections_cell

    w = colocation_weights(np.array([[10.0, 10.0], [10.5, 10.2], [10.9, 10.9], [100.0, 5.0]]), 4.0)
    assert w.tolist() == pytest.approx([1 / 3, 1 / 3, 1 / 3, 1.0])
    assert colocation_weights(np.zeros((0, 2)), 4.0).shape == (0,)
    assert detections_cell(CameraModel.from_fov(640, 480, 70.0)) == pytest.approx(8.0)


def _unique_inverse_counts(keys):
    """The reference: ``1 / count`` of each key from ``np.unique`` (what the counting table replaced)."""
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    return 1.0 / counts[inverse.ravel()].astype(np.float64)


@pytest.mark.parametrize(
    "low, high, n",
    [(0, 50, 700), (0, 20_000, 700), (0, 1 << 40, 300), (-5, 5, 100), (0, 3, 1)],  # table, table, sort, sort, one key
)
def test_inverse_counts_match_the_sorted_count(low, high, n):
    from viscompass.absolute.compass import inverse_counts

    keys = np.random.default_rng(high).integers(low, high, n)
    assert np.array_equal(inverse_counts(keys), _unique_inverse_counts(keys))


def test_colocation_and_shared_match_weights_match_the_sorted_count():
    from viscompass.absolute.compass import colocation_weights, shared_match_weights

    rng = np.random.default_rng(5)
    points = rng.uniform(0, 640, (700, 2)) * np.array([1.0, 0.75]) - 3.0
    cells = np.floor(points / 8.0).astype(np.int64)
    _, row = np.unique(cells, axis=0, return_inverse=True)
    assert np.array_equal(colocation_weights(points, 8.0), _unique_inverse_counts(row.ravel()))
    far = np.array([[0.0, 0.0], [1e18, 1e18], [0.5, 0.5]])  # cells too many for one integer: the 2-D sort
    assert colocation_weights(far, 1.0).tolist() == [0.5, 1.0, 0.5]
    rows = rng.integers(0, 16_000, 700)
    assert np.array_equal(shared_match_weights(rows), _unique_inverse_counts(rows))


def test_the_frame_attitude_removes_the_tilt_error(orb_map, panorama, small_camera):
    """A view pitched 8 degrees down and rolled 6: told its attitude, the compass is as exact as
    for a level view; not told, the roll shears its bearings."""
    compass = AbsoluteCompass(compact_map(orb_map))
    tilted = ViewJitter(pitch_deg=8.0, roll_deg=6.0)
    told, untold = [], []
    for h in BETWEEN[::4]:
        image = render_view(panorama, small_camera, math.radians(h), tilted)
        for out, attitude in ((told, (math.radians(8.0), math.radians(6.0))), (untold, None)):
            p = compass.predict(image, attitude=attitude)
            out.append(abs(math.degrees(float(angle_diff(p.heading, math.radians(h))))))
    assert max(told) < 0.5
    assert np.median(told) < np.median(untold)


def test_real_views_with_their_attitude_are_solved_in_3d_and_know_their_error():
    """The shared Strecha Herz-Jesus views (every 3rd one the map), each with its real attitude."""
    from viscompass.absolute import finished_map
    from viscompass.features import create_detector
    from viscompass.images import read_image
    from viscompass.io import load_dataset
    from viscompass.io.map_build import dataset_map

    root = shared("strecha", "Herz-Jesus-P8")
    fmap, _ = dataset_map(root / "map", create_detector("orb", 1000))
    compass = AbsoluteCompass(finished_map(fmap))
    errors, covered = [], []
    for entry in load_dataset(root / "test").entries:
        p = compass.predict(read_image(entry.path), attitude=entry.attitude)
        assert p.method == "pose3d" and p.position is not None
        err = abs(float(angle_diff(p.heading, math.radians(entry.heading_deg))))
        errors.append(math.degrees(err))
        covered.append(err <= 2 * p.estimate.heading_std)
        assert math.dist(p.position, (entry.x, entry.y)) < 0.5
    assert np.median(errors) < 1.0 and max(errors) < 3.0
    assert np.mean(covered) >= 0.8


@pytest.mark.parametrize("n", [1, 2, 40, 1000])
def test_colocation_weights_count_each_cell_as_a_2d_unique_does(n) -> None:
    """The weights are ``1 / matches in the cell``, as counted by ``np.unique(axis=0)`` on the
    cells: identical whichever way the cells are keyed (a far-off point takes the 2-D path)."""
    from viscompass.absolute.compass import colocation_weights

    rng = np.random.default_rng(n)
    points = rng.uniform(-40.0, 700.0, (n, 2))
    points[: n // 3] = points[0] + rng.uniform(0.0, 6.0, (n // 3, 2))  # a pile-up in a few cells
    for p in (points, np.vstack([points, [[4e18, -4e18]]])):
        cells = np.floor(p / 8.0).astype(np.int64)
        _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
        assert np.array_equal(colocation_weights(p, 8.0), 1.0 / counts[inverse.ravel()])
