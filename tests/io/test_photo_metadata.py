import math

import numpy as np
import pytest

from tests.support.photos import photo_jpeg
from viscompass.errors import DatasetError
from viscompass.io import initial_heading_from_metadata, metadata_yaw_series, read_photo_attitude
from viscompass.io.photo_metadata import compass_to_heading

DJI = {
    "drone-dji:GimbalYawDegree": "+12.30",
    "drone-dji:GimbalPitchDegree": "-90.00",
    "drone-dji:GimbalRollDegree": "+0.50",
    "drone-dji:FlightYawDegree": "+15.10",
    "drone-dji:FlightPitchDegree": "-2.00",
}


def test_dji_gimbal_yaw_is_preferred_and_converted_to_a_counter_clockwise_heading(tmp_path):
    a = read_photo_attitude(photo_jpeg(tmp_path / "DJI_0001.JPG", DJI))
    assert a.source == "GimbalYawDegree" and a.compass_deg == pytest.approx(12.3)
    assert math.degrees(a.heading) == pytest.approx(90.0 - 12.3)
    assert a.pitch_deg == pytest.approx(90.0) and a.roll_deg == pytest.approx(0.5)  # -90 = nadir -> 90 below the horizon


def test_dji_flight_yaw_when_there_is_no_gimbal(tmp_path):
    a = read_photo_attitude(photo_jpeg(tmp_path / "a.jpg", {"drone-dji:FlightYawDegree": "-170.0"}))
    assert a.source == "FlightYawDegree" and math.degrees(a.heading) == pytest.approx(260.0)


def test_sensefly_pix4d_camera_tags(tmp_path):
    tags = {"Camera:Yaw": "250.0", "Camera:Pitch": "3.0", "Camera:Roll": "-1.5"}
    a = read_photo_attitude(photo_jpeg(tmp_path / "IMG_0001.JPG", tags))
    assert a.source == "Yaw" and math.degrees(a.heading) == pytest.approx(200.0)  # 90 - 250 = -160 = 200
    assert a.pitch_deg == pytest.approx(87.0) and a.roll_deg == pytest.approx(-1.5)  # tilt from nadir


def test_parrot_camera_tags(tmp_path):
    tags = {"drone-parrot:CameraYawDegree": "-45.0", "drone-parrot:CameraPitchDegree": "-80.0"}
    a = read_photo_attitude(photo_jpeg(tmp_path / "P0001.JPG", tags))
    assert a.source == "CameraYawDegree" and math.degrees(a.heading) == pytest.approx(135.0) and a.pitch_deg == 80.0


def test_exif_image_direction_is_the_fallback_and_a_plain_photo_has_none(tmp_path):
    a = read_photo_attitude(photo_jpeg(tmp_path / "phone.jpg", direction=90.0))
    assert a.source == "GPSImgDirection" and math.degrees(a.heading) == pytest.approx(0.0, abs=1e-9)
    assert a.pitch_deg is None
    assert read_photo_attitude(photo_jpeg(tmp_path / "plain.jpg")) is None


def test_a_broken_file_is_a_dataset_error(tmp_path):
    (tmp_path / "x.jpg").write_bytes(b"not a jpeg")
    with pytest.raises(DatasetError, match="cannot be read"):
        read_photo_attitude(tmp_path / "x.jpg")


def test_compass_to_heading_wraps():
    assert math.degrees(compass_to_heading(359.0)) == pytest.approx(91.0)
    assert math.degrees(compass_to_heading(-270.0)) == pytest.approx(0.0, abs=1e-9)


def test_metadata_truth_is_unwrapped_counter_clockwise_from_the_first_frame_with_exif_times(tmp_path):
    compass = [350.0, 10.0, 40.0, 20.0]  # right turns through north, then left: yaw -20, -50, -30
    for i, c in enumerate(compass):
        photo_jpeg(tmp_path / f"{i:04d}.jpg", {"drone-dji:GimbalYawDegree": str(c)}, taken=f"2024:05:01 10:00:{5 * i:02d}")
    photo_jpeg(tmp_path / "0004.jpg")  # no attitude: not in the truth
    truth = metadata_yaw_series(tmp_path)
    assert truth.frame.tolist() == [0, 1, 2, 3]
    np.testing.assert_allclose(truth.yaw_deg, [0.0, -20.0, -50.0, -30.0], atol=1e-9)
    np.testing.assert_allclose(truth.t, [0.0, 5.0, 10.0, 15.0])
    assert math.degrees(initial_heading_from_metadata(tmp_path)) == pytest.approx(100.0)


def test_no_metadata_at_all_says_what_to_do(tmp_path):
    photo_jpeg(tmp_path / "0000.jpg")
    with pytest.raises(DatasetError, match="--truth"):
        metadata_yaw_series(tmp_path)
    with pytest.raises(DatasetError, match="--initial-heading"):
        initial_heading_from_metadata(tmp_path)
