"""The panorama dataset writer: camera_info YAML."""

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
