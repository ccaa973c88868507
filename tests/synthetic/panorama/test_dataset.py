"""The panorama dataset writer: camera_info YAML, map and test sets from a photograph."""

from viscompass.camera import CameraModel


def test_camera_info_yaml_round_trips_distortion_models(tmp_path):
    from viscompass.synthetic.panorama.dataset import camera_info_yaml

    for model, coefficients in (
        ("plumb_bob", (0.1, -0.02, 0.001, 0.0, 0.003)),
        ("rational_polynomial", (0.1, -0.02, 0.0, 0.0, 0.01, 0.2, 0.0, 0.0)),
    ):
        cam = CameraModel(640, 480, (500.0, 0, 320.0, 0, 505.0, 240.0, 0, 0, 1), coefficients, model)
        path = tmp_path / f"{model}.yaml"
        path.write_text(camera_info_yaml(cam))
        back = CameraModel.from_camera_info(path)
        assert (back.distortion_model, back.distortion, back.matrix) == (model, coefficients, cam.matrix)


def test_render_panorama_sets_from_the_shipped_photo(tmp_path):
    import pytest

    from viscompass.errors import ViscompassError
    from viscompass.io import load_dataset
    from viscompass.synthetic.panorama import render_panorama_sets

    calls: list[tuple[str, int]] = []

    def progress(items, desc, total):
        calls.append((desc, total))
        return iter(items)

    out = tmp_path / "pano"
    sets = render_panorama_sets(out, map_headings=4, test_views=2, size=(160, 120), hfov_deg=60.0, progress=progress)
    assert (sets.map_dir, sets.test_dir, sets.map_views, sets.test_views) == (out / "map", out / "test", 4, 2)
    assert calls == [("render", 6)]
    assert [e.heading_deg for e in load_dataset(sets.map_dir).entries] == [0.0, 90.0, 180.0, 270.0]
    assert len(load_dataset(sets.test_dir)) == 2
    camera = CameraModel.from_camera_info(sets.test_dir / "camera.yaml")
    assert (camera.width, camera.height) == (160, 120) and abs(camera.hfov_deg - 60.0) < 1e-3
    for bad in (dict(map_headings=1), dict(test_views=-1)):
        with pytest.raises(ViscompassError, match="at least 2 map headings"):
            render_panorama_sets(tmp_path / "bad", **bad)
    with pytest.raises(ViscompassError):
        render_panorama_sets(tmp_path / "bad", panorama=tmp_path / "missing.jpg")
    assert not (tmp_path / "bad").exists()
