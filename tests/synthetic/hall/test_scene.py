"""The ray-cast RoboCup hall: geometry seen through the camera model, game conditions, datasets."""

import math

import cv2
import numpy as np
import pytest

from viscompass.absolute import AbsoluteCompass, MapView, build_feature_map
from viscompass.camera import CameraModel, CameraMount
from viscompass.errors import ViscompassError
from viscompass.features import create_detector
from viscompass.io import load_dataset
from viscompass.synthetic.hall.scene import (
    FIVE_MAP_POSITIONS,
    SURFACES,
    GameConditions,
    HallConfig,
    HallScene,
    Person,
    field_grid,
    random_game_conditions,
    render_hall_dataset,
)

GOAL = SURFACES.index("goal")
CONFIG = HallConfig()
POST_X = CONFIG.field_length / 2 - CONFIG.line_width / 2  # front face of the posts
POST_Y = CONFIG.goal_width / 2 + CONFIG.post_width / 2  # post axis


@pytest.fixture(scope="module")
def scene():
    return HallScene(seed=0)


@pytest.fixture(scope="module")
def camera():
    return CameraModel.from_fov(160, 120, 70.0)


def _distorted(width=160, height=120):
    f = 0.75 * width
    info = {
        "image_width": width,
        "image_height": height,
        "camera_matrix": {"data": [f, 0, width / 2 - 0.5, 0, f, height / 2 - 0.5, 0, 0, 1]},
        "distortion_model": "plumb_bob",
        "distortion_coefficients": {"data": [-0.3, 0.09, 0.0, 0.0, 0.0]},
    }
    return CameraModel.from_camera_info_dict(info)


def _goal_runs(labels_row):
    """(first, last) columns of each run of goal pixels in one image row."""
    cols = np.flatnonzero(labels_row == GOAL)
    if cols.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(cols) > 1)
    starts = np.concatenate([[cols[0]], cols[breaks + 1]])
    ends = np.concatenate([cols[breaks], [cols[-1]]])
    return list(zip(starts, ends))


def test_goal_posts_symmetric_about_the_centre_column(scene, camera):
    labels = scene.surface_labels(camera, 0.0, 0.0, 0.0)
    row = camera.height // 2 + 5  # below the horizon, above the foot of the posts
    runs = _goal_runs(labels[row])  # front posts outermost, the net's back bars inside them
    assert len(runs) == 4
    centre = (camera.width - 1) / 2
    for (a0, a1), (b0, b1) in zip(runs, runs[::-1]):
        assert (a0 + b1) / 2 == centre and (a1 + b0) / 2 == centre
    # The left post spans from its front outer corner to its back inner corner (its inner side
    # face is visible from the centre); pixel centres inside that span see the post.
    pw, half = CONFIG.post_width, CONFIG.goal_width / 2
    outer, inner = camera.project(np.array([[POST_X, half + pw, 0.0], [POST_X + pw, half, 0.0]]))[:, 0]
    (l0, l1) = runs[0]
    assert l0 - 1 < outer <= l0 and l1 <= inner < l1 + 1


@pytest.mark.parametrize("make_camera", [lambda: CameraModel.from_fov(160, 120, 70.0), _distorted], ids=["pinhole", "distorted"])
def test_post_seen_at_the_bearing_computed_by_hand(scene, make_camera):
    cam = make_camera()
    x, y, heading = 1.2, -0.9, math.radians(25.0)
    for post_y in (POST_Y, -POST_Y):
        bearing = math.atan2(post_y - y, POST_X + CONFIG.post_width / 2 - x) - heading
        ray = np.array([[math.cos(bearing), math.sin(bearing), 0.0]])  # horizontal: camera height
        u, v = cam.project(ray)[0]
        labels = scene.surface_labels(cam, x, y, heading)
        assert labels[round(v), round(u)] == GOAL
        runs = _goal_runs(labels[round(v)])
        assert any(a - 0.5 <= u <= b + 0.5 for a, b in runs)


def test_looking_straight_down_sees_carpet_and_lines(scene):
    down = CameraModel.from_fov(32, 32, 10.0, CameraMount(pitch=math.pi / 2))
    c = 15  # the centre 2x2 pixels straddle the optical axis
    expectations = {(0.3, 0.2): False, (0.0, 0.0): True, (0.0, 1.0): True, (0.75, 0.0): True, (-3.5, 1.5): True}
    for (x, y), on_line in expectations.items():
        patch = scene.render(down, x, y, 0.0)[c : c + 2, c : c + 2].reshape(-1, 3).mean(axis=0)
        b, g, r = patch
        if on_line:
            assert min(b, g, r) > 150, (x, y, patch)
        else:
            assert g > r + 40 and g > b + 40, (x, y, patch)


def test_opposite_headings_share_the_field_but_not_the_walls(scene, camera):
    a = cv2.GaussianBlur(scene.render(camera, 0.0, 0.0, 0.0), (0, 0), 2).astype(float)
    b = cv2.GaussianBlur(scene.render(camera, 0.0, 0.0, math.pi), (0, 0), 2).astype(float)
    horizon = camera.height // 2
    lower = np.abs(a[horizon + 10 :] - b[horizon + 10 :]).mean()
    upper = np.abs(a[: horizon - 15] - b[: horizon - 15]).mean()
    assert lower < 6.0
    assert upper > 4 * lower and upper > 15.0


def test_pitched_mount_sees_more_field(scene):
    field = SURFACES.index("field")
    fractions = []
    for pitch in (0.0, 20.0):
        cam = CameraModel.from_fov(160, 120, 70.0, CameraMount(pitch=math.radians(pitch)))
        fractions.append(float(np.mean(scene.surface_labels(cam, 0.0, 0.0, 0.0) == field)))
    assert 0.4 < fractions[0] < 0.6 and fractions[1] > fractions[0] + 0.2


def test_determinism_and_seed(camera):
    a = HallScene(seed=3).render(camera, 1.0, 1.0, 0.7)
    assert np.array_equal(a, HallScene(seed=3).render(camera, 1.0, 1.0, 0.7))
    assert not np.array_equal(a, HallScene(seed=4).render(camera, 1.0, 1.0, 0.7))
    game = random_game_conditions(np.random.default_rng(5))
    g1 = HallScene(seed=3).render(camera, 1.0, 1.0, 0.7, game, np.random.default_rng(9))
    g2 = HallScene(seed=3).render(camera, 1.0, 1.0, 0.7, game, np.random.default_rng(9))
    assert np.array_equal(g1, g2)


def test_game_conditions_change_the_image(scene, camera):
    clean = scene.render(camera, 0.0, 0.0, 0.0).astype(float)
    lit = scene.render(camera, 0.0, 0.0, 0.0, GameConditions(gain=1.2, colour_cast=(1.0, 0.95, 1.05))).astype(float)
    assert abs(lit.mean() - 1.2 * clean.mean()) < 0.1 * clean.mean()
    blurred = scene.render(camera, 0.0, 0.0, 0.0, GameConditions(blur_length=5.0))
    assert cv2.Laplacian(blurred, cv2.CV_64F).var() < 0.7 * cv2.Laplacian(clean.astype(np.uint8), cv2.CV_64F).var()
    walls = GameConditions(wall_light=(1.3, 1.0, 0.7, 1.0))
    east, west = (scene.render(camera, 0.0, 0.0, h, walls).astype(float) for h in (0.0, math.pi))
    assert east[:40].mean() > 1.15 * clean[:40].mean()
    assert west[:40].mean() < 0.85 * scene.render(camera, 0.0, 0.0, math.pi)[:40].astype(float).mean()


def test_people_occlude_the_background(scene, camera):
    person = SURFACES.index("person")
    game = GameConditions(people=(Person(7.0, 0.0), Person(2.0, 3.6, 1.8, 3, 4)))
    labels = scene.surface_labels(camera, 0.0, 0.0, 0.0, game)
    assert np.mean(labels == person) > 0.002  # the one behind the east boards shows above them
    assert not np.any(scene.surface_labels(camera, 0.0, 0.0, 0.0) == person)
    assert np.any(scene.surface_labels(camera, 0.0, 0.0, math.atan2(3.6, 2.0), game) == person)
    assert not np.array_equal(scene.render(camera, 0.0, 0.0, 0.0, game), scene.render(camera, 0.0, 0.0, 0.0))


def test_random_game_conditions_are_plausible():
    rng = np.random.default_rng(0)
    bx, by = CONFIG.board_half
    counts = []
    for _ in range(50):
        game = random_game_conditions(rng)
        counts.append(len(game.people))
        assert 0.7 < game.gain < 1.3 and 0.0 <= game.blur_length <= 5.0 and len(game.wall_light) == 4
        for p in game.people:
            inside_hall = abs(p.x) < CONFIG.hall_length / 2 and abs(p.y) < CONFIG.hall_width / 2
            off_field = abs(p.x) > bx or abs(p.y) > by or abs(p.y) > CONFIG.field_width / 2
            assert inside_hall and off_field
    assert min(counts) == 0 and max(counts) >= 6


def test_field_grid_matches_the_paper():
    grid = field_grid()
    assert len(grid) == 70
    xs, ys = sorted({x for x, _ in grid}), sorted({y for _, y in grid})
    assert xs[0] == -4.5 and xs[-1] == 4.5 and np.allclose(np.diff(xs), 1.0)
    assert ys[0] == -3.0 and ys[-1] == 3.0 and np.allclose(np.diff(ys), 1.0)


def test_positions_outside_the_boards_are_refused(scene, camera):
    with pytest.raises(ValueError, match="outside the advertising boards"):
        scene.render(camera, 6.0, 0.0, 0.0)


def test_render_hall_dataset_layout(tmp_path, scene, camera):
    map_dir, test_dir = render_hall_dataset(tmp_path / "hall", camera, grid=(2, 2), headings=4, seed=1, scene=scene)
    maps, tests = load_dataset(map_dir), load_dataset(test_dir)
    assert [e.heading_deg for e in maps.entries] == [0.0, 90.0, 180.0, 270.0]
    assert all((e.x, e.y) == (0.0, 0.0) for e in maps.entries)
    assert len(tests) == 16 and {(e.x, e.y) for e in tests.entries} == set(field_grid((2, 2)))
    offsets = [(e.heading_deg - 90.0 * (i % 4) + 180.0) % 360.0 - 180.0 for i, e in enumerate(tests.entries)]
    assert max(abs(o) for o in offsets) <= 5.0 and any(abs(o) > 0.1 for o in offsets)
    assert maps.camera_file is not None and CameraModel.from_camera_info(maps.camera_file).width == 160
    image = cv2.imread(str(tests.entries[5].path))
    assert image.shape == (120, 160, 3)
    header = (test_dir / "index.csv").read_text().splitlines()[0]
    assert header == "file,heading_deg,x,y"


def test_random_test_headings_are_uniform_and_reproducible(tmp_path, scene):
    camera = CameraModel.from_fov(32, 24, 70.0)  # the headings are drawn before rendering: tiny views will do

    def headings(folder: str) -> list[float]:
        _, test_dir = render_hall_dataset(
            tmp_path / folder, camera, grid=(1, 1), headings=40, seed=3, scene=scene, test_headings="random"
        )
        return [e.heading_deg for e in load_dataset(test_dir).entries]

    first = headings("a")
    assert first == headings("b")  # seeded
    assert abs(np.corrcoef(np.arange(40), first)[0, 1]) < 0.5  # fixed headings rise with the index: ~1
    assert np.histogram(first, bins=4, range=(0, 360))[0].min() >= 4
    with pytest.raises(ValueError, match="test headings"):
        render_hall_dataset(tmp_path / "c", camera, grid=(1, 1), headings=2, scene=scene, test_headings="sorted")


def test_compass_finds_the_heading_near_the_centre(scene):
    cam = CameraModel.from_fov(320, 240, 70.0)
    views = [
        MapView(f"m{k}", math.radians(22.5 * k), (lambda h=math.radians(22.5 * k): scene.render(cam, 0.0, 0.0, h)))
        for k in range(16)
    ]
    compass = AbsoluteCompass(build_feature_map(views, create_detector("orb", max_features=1000), cam))
    rng = np.random.default_rng(2)
    for truth_deg in (37.0, 151.0, 248.0, 320.0):
        game = GameConditions(gain=0.9, offset=5.0, blur_length=2.0, noise_sigma=2.0, people=(Person(-7.0, 5.0),))
        image = scene.render(cam, 0.4, -0.3, math.radians(truth_deg), game, rng)
        prediction = compass.predict(image)
        assert prediction.heading_deg is not None
        assert abs((prediction.heading_deg - truth_deg + 180.0) % 360.0 - 180.0) < 10.0


def test_building_the_shipped_textures_names_a_missing_panel_panorama(tmp_path) -> None:
    from viscompass.synthetic.hall.textures import build_shipped_textures

    src = tmp_path / "panoramas"
    src.mkdir()
    rng = np.random.default_rng(0)
    for name in ("pmndrs-workshop", "pmndrs-lab", "pmndrs-lobby", "blender-interior", "pmndrs-warehouse", "pmndrs-hall"):
        cv2.imwrite(str(src / f"{name}.png"), rng.integers(0, 256, (400, 800, 3), dtype=np.uint8))
    with pytest.raises(FileNotFoundError, match=r"blender-city\.png is missing"):
        build_shipped_textures(src, tmp_path / "out")
    assert (tmp_path / "out" / "wall_east.jpg").is_file()  # the walls were cut before the panels


def test_render_hall_sets_counts_views_and_reports_progress(tmp_path):
    from viscompass.synthetic.hall import render_hall_sets

    calls: list[tuple[str, int]] = []

    def progress(items, desc, total):
        calls.append((desc, total))
        return iter(items)

    sets = render_hall_sets(
        tmp_path / "hall", grid=(1, 1), headings=2, size=(80, 60), pitch_deg=10.0, map_positions="five", progress=progress
    )
    assert (sets.map_dir, sets.test_dir) == (tmp_path / "hall" / "map", tmp_path / "hall" / "test")
    assert (sets.map_views, sets.test_views, sets.map_positions, sets.test_positions) == (10, 2, 5, 1)
    assert calls == [("render", 12)]
    maps, tests = load_dataset(sets.map_dir), load_dataset(sets.test_dir)
    assert len(maps) == 10 and {(e.x, e.y) for e in maps.entries} == set(FIVE_MAP_POSITIONS) and len(tests) == 2
    camera = CameraModel.from_camera_info(sets.map_dir / "camera.yaml")
    assert (camera.width, camera.height) == (80, 60)
    for bad, match in (
        (dict(headings=1), "at least 2 headings"),
        (dict(pitch_deg=90.0), "pitch 90.0 deg is out of range"),
        (dict(map_positions="four"), "map positions 'four'"),
        (dict(test_headings="sorted"), "test headings 'sorted'"),
    ):
        with pytest.raises(ViscompassError, match=match):
            render_hall_sets(tmp_path / "bad", **bad)
    assert not (tmp_path / "bad").exists()
