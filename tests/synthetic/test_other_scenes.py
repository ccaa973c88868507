"""Views of scenes that are not in a map (the calibration's negatives)."""

import math

import cv2
import numpy as np
import pytest

from viscompass.camera import CameraModel
from viscompass.errors import InvalidImageError, ViscompassError
from viscompass.synthetic.other_scenes import (
    KINDS,
    MIRRORED,
    explains_scene,
    noise_views,
    pattern_views,
    photo_files,
    render_other_scenes,
)


def test_every_kind_is_rendered_at_the_camera_size(tmp_path):
    camera = CameraModel.from_fov(160, 120, 70.0)
    photo = tmp_path / "corridor.png"
    rng = np.random.default_rng(0)
    cv2.imwrite(str(photo), rng.integers(0, 255, (90, 300, 3), dtype=np.uint8))
    views = render_other_scenes(camera, views=3, noise=4, patterns=3, photos=[photo], photo_views_each=4, seed=1)
    kinds = [v.source.split(":")[0] for v in views]
    assert kinds == ["panorama"] * 6 + ["aerial"] * 3 + ["pattern"] * 3 + ["photo"] * 4 + ["noise"] * 4
    assert {v.source for v in views[3:6]} == {"panorama:blender-courtyard" + MIRRORED}
    assert {v.source for v in views if v.source.startswith("photo")} == {"photo:corridor.png"}
    assert set(kinds) == set(KINDS)
    assert all(v.image.shape == (120, 160, 3) and v.image.dtype == np.uint8 for v in views)
    assert all((v.heading is not None) == v.source.startswith("panorama") for v in views)
    assert len({v.name for v in views}) == len(views)
    # views of one scene differ from each other (headings, crops), and a rerun is identical
    assert not np.array_equal(views[0].image, views[1].image) and not np.array_equal(views[6].image, views[7].image)
    photos = [v.image for v in views if v.source.startswith("photo")]
    assert np.array_equal(photos[1], photos[0][:, ::-1])  # the centre crop and its mirror image
    again = render_other_scenes(camera, views=3, noise=4, patterns=3, photos=[photo], photo_views_each=4, seed=1)
    assert all(np.array_equal(a.image, b.image) for a, b in zip(views, again))
    assert len(render_other_scenes(camera, views=3, noise=0, patterns=0, mirrored=False)) == 6


def test_patterns_repeat_their_texture():
    frames = pattern_views(CameraModel.from_fov(160, 120, 70.0), 3, np.random.default_rng(0))
    assert [f.source for f in frames] == ["pattern"] * 3
    assert all(float(f.image.std()) > 20.0 for f in frames)


def test_a_bad_photo_is_reported_and_skipped_or_raises(tmp_path):
    camera = CameraModel.from_fov(80, 60, 70.0)
    good, bad = tmp_path / "a.png", tmp_path / "b.jpg"
    cv2.imwrite(str(good), np.full((60, 80, 3), 90, np.uint8))
    bad.write_bytes(b"not an image")
    told = []
    views = render_other_scenes(camera, views=1, noise=0, patterns=0, photos=[good, bad], on_bad=lambda p, r: told.append(p))
    assert told == [bad] and sum(v.source.startswith("photo") for v in views) == 4
    with pytest.raises(InvalidImageError):
        render_other_scenes(camera, views=1, noise=0, patterns=0, photos=[bad])


def test_a_folder_of_negatives_lists_its_images_or_names_the_problem(tmp_path):
    (tmp_path / "b.JPG").write_bytes(b"x")
    (tmp_path / "a.png").write_bytes(b"x")
    (tmp_path / "notes.txt").write_text("no image")
    assert [p.name for p in photo_files(tmp_path)] == ["a.png", "b.JPG"]
    with pytest.raises(ViscompassError, match="is not a folder"):
        photo_files(tmp_path / "missing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ViscompassError, match="holds no image"):
        photo_files(empty)


def test_noise_frames_have_texture_except_the_flat_one():
    frames = noise_views(CameraModel.from_fov(80, 60, 70.0), 4, np.random.default_rng(0))
    stds = [float(f.image.std()) for f in frames]
    assert min(stds[:3]) > 20.0 and stds[3] < 5.0


def test_a_scene_is_explained_only_by_one_constant_offset():
    rendered = np.radians([0.0, 40.0, 80.0, 120.0, 160.0, 200.0])
    shifted = [float(r) + 1.0 + (0.05 if i % 2 else -0.05) for i, r in enumerate(rendered)]
    assert explains_scene(rendered, shifted)
    rng = np.random.default_rng(3)
    assert not explains_scene(rendered, list(rng.uniform(0, 2 * math.pi, 6)))
    assert not explains_scene(rendered, [shifted[0], shifted[1], None, None, None, None])  # two agree: too few
    # three of twelve agreeing is not a third of the answered views
    many = np.radians(np.arange(12) * 30.0)
    answers = [float(many[i]) + 0.5 if i < 3 else float(rng.uniform(0, 2 * math.pi)) for i in range(12)]
    assert not explains_scene(many, answers, tolerance=math.radians(2.0))
