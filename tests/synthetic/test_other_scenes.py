"""Views of scenes that are not in a map (the calibration's negatives)."""

import math

import numpy as np

from viscompass.camera import CameraModel
from viscompass.synthetic.other_scenes import KINDS, explains_scene, noise_views, render_other_scenes


def test_every_kind_is_rendered_at_the_camera_size():
    camera = CameraModel.from_fov(160, 120, 70.0)
    views = render_other_scenes(camera, views=3, noise=4, seed=1)
    assert [v.source.split(":")[0] for v in views] == ["panorama"] * 3 + ["aerial"] * 3 + ["noise"] * 4
    assert {v.source.split(":")[0] for v in views} == set(KINDS)
    assert all(v.image.shape == (120, 160, 3) and v.image.dtype == np.uint8 for v in views)
    assert all((v.heading is not None) == v.source.startswith("panorama") for v in views)
    assert len({v.name for v in views}) == len(views)
    # views of one scene differ from each other (headings, crops), and a rerun is identical
    assert not np.array_equal(views[0].image, views[1].image) and not np.array_equal(views[3].image, views[4].image)
    again = render_other_scenes(camera, views=3, noise=4, seed=1)
    assert all(np.array_equal(a.image, b.image) for a, b in zip(views, again))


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
