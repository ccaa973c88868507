"""Reading and checking images: what to_gray refuses, in one line that names the problem."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.support.images import declared_size_jpeg, declared_size_png
from viscompass import inputs
from viscompass.errors import InvalidImageError, ViscompassError
from viscompass.images import decode_image, header_size, read_image, read_mask, to_gray


@pytest.mark.parametrize(
    "image, phrase",
    [
        (np.ones((240, 320), np.int32), "pixel type int32"),
        (np.eye(240, 320, dtype=np.bool_), "pixel type bool"),
        (np.ones((240, 320), np.int8), "pixel type int8"),
        (np.zeros((0, 320), np.uint8), "empty"),
        (np.zeros((240, 320, 2), np.uint8), "has shape"),
        (np.zeros((4, 240, 320, 3), np.uint8), "has shape"),
        (np.full((240, 320), 7, np.uint8), "blank"),
        (np.full((10, 320), 7, np.uint8), "320x10 pixels"),
        ([[1, 2], [3, 4]], "not a numpy image array"),
    ],
    ids=["int32", "bool", "int8", "zero_rows", "two_channels", "4d", "blank", "thin", "list"],
)
def test_to_gray_refuses(image, phrase):
    with pytest.raises(InvalidImageError) as info:
        to_gray(image, "frame")
    message = str(info.value)
    assert "\n" not in message
    assert phrase in message


# ------------------------------------------------------------------ hostile files


def test_a_jpeg_declaring_30000x30000_is_refused_from_its_header(tmp_path, monkeypatch):
    monkeypatch.delenv(inputs.MAX_PIXELS_ENV, raising=False)
    path = tmp_path / "bomb.jpg"
    path.write_bytes(declared_size_jpeg(30000, 30000))
    assert path.stat().st_size < 50_000
    start = time.perf_counter()
    with pytest.raises(InvalidImageError) as info:
        read_image(path)
    assert time.perf_counter() - start < 1.0  # decoding it takes ~30 s and 6.8 GB
    message = str(info.value)
    assert "bomb.jpg" in message and "900.0 MP" in message and "40.0 MP" in message and "VISCOMPASS_MAX_PIXELS" in message


def test_a_png_declaring_60000x60000_is_an_invalid_image_not_a_cv2_error(tmp_path):
    path = tmp_path / "bomb.png"
    path.write_bytes(declared_size_png(60000, 60000))
    with pytest.raises(InvalidImageError, match="3600.0 MP"):
        read_image(path)


def test_the_budget_names_the_declared_size_and_can_be_lowered_or_raised(tmp_path, monkeypatch):
    path = tmp_path / "mid.png"
    path.write_bytes(declared_size_png(5000, 4000))  # 20 MP: within the default budget
    monkeypatch.setenv(inputs.MAX_PIXELS_ENV, "1000000")
    with pytest.raises(InvalidImageError, match=r"declares 5000x4000 pixels \(20.0 MP\), more than the budget of 1.0 MP"):
        read_image(path)
    monkeypatch.setattr(inputs, "MAX_PIXELS", 10_000)  # the module setting wins over the environment
    assert inputs.max_pixels() == 10_000
    with pytest.raises(InvalidImageError, match="budget of 0.0 MP"):
        read_image(path)
    monkeypatch.setattr(inputs, "MAX_PIXELS", None)
    monkeypatch.setenv(inputs.MAX_PIXELS_ENV, "many")
    with pytest.raises(ViscompassError, match="VISCOMPASS_MAX_PIXELS='many' is not a positive number"):
        read_image(path)


def test_a_normal_image_reads_under_the_budget(tmp_path):
    image = (np.random.default_rng(1).random((48, 64, 3)) * 255).astype(np.uint8)
    path = tmp_path / "ok.png"
    cv2.imwrite(str(path), image)
    np.testing.assert_array_equal(read_image(path), image)
    assert decode_image(path.read_bytes(), "ok").shape == (48, 64, 3)
    assert header_size(path.read_bytes()) == (64, 48)


def test_opencv_is_capped_at_the_budget_too():
    # set by ``import viscompass`` before cv2 is imported (OpenCV reads it once)
    assert int(os.environ[inputs.OPENCV_MAX_PIXELS_ENV]) > 0
    code = (
        "import os; os.environ['VISCOMPASS_MAX_PIXELS'] = '1000'; os.environ.pop('OPENCV_IO_MAX_IMAGE_PIXELS', None)\n"
        "import viscompass, cv2, numpy as np\n"
        "assert os.environ['OPENCV_IO_MAX_IMAGE_PIXELS'] == '1000'\n"
        "png = cv2.imencode('.png', np.zeros((100, 100), np.uint8))[1]\n"
        "try:\n    cv2.imdecode(png, cv2.IMREAD_UNCHANGED)\nexcept cv2.error:\n    print('capped')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "capped"


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "frame.png"
    os.mkfifo(fifo)
    with pytest.raises(InvalidImageError, match="is a FIFO"):
        read_image(fifo)
    with pytest.raises(ViscompassError, match="is a FIFO"):
        read_mask(fifo)


@pytest.mark.parametrize(
    "make, phrase",
    [
        (lambda d: d, "is a folder"),
        (lambda d: Path("/dev/zero"), "is a character device"),
        (lambda d: d / "missing.png", "does not exist"),
        (lambda d: d / "nul\x00.png", "contains a NUL byte"),
    ],
    ids=["folder", "device", "missing", "nul"],
)
def test_what_is_not_a_regular_file_is_refused(tmp_path, make, phrase):
    with pytest.raises(InvalidImageError, match=phrase):
        read_image(make(tmp_path))


def test_a_symlink_loop_is_refused(tmp_path):
    (tmp_path / "a.png").symlink_to(tmp_path / "b.png")
    (tmp_path / "b.png").symlink_to(tmp_path / "a.png")
    with pytest.raises(InvalidImageError, match="symbolic link loop"):
        read_image(tmp_path / "a.png")


def test_a_mask_over_the_budget_is_refused(tmp_path):
    path = tmp_path / "mask.png"
    path.write_bytes(declared_size_png(60000, 60000))
    with pytest.raises(ViscompassError, match="mask image .* declares"):
        read_mask(path)


def test_draw_text_box_keeps_white_text_readable_over_a_bright_image():
    from viscompass.images import draw_text_box

    canvas = np.full((120, 300, 3), 250, np.uint8)  # bright ground or sky
    out = draw_text_box(canvas, ["yaw 12.00 deg", "conf 0.90"])
    assert out is canvas
    band = canvas[:40, :100]
    assert band.min() < 100 and band.max() >= 200  # dark band, white text on it
    assert (canvas[100:, 200:] == 250).all()  # the rest of the frame untouched
