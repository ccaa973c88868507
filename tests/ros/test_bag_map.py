"""bag map in the library: frame selection by heading step and gap, the map built from a bag."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.support.bags import Frame, headings_deg, rendered_frames, write_bag
from viscompass.camera import CameraModel
from viscompass.errors import BagError, ViscompassError
from viscompass.features import create_detector
from viscompass.ros.bag_map import MapOptions, build_bag_map, select_frames
from viscompass.ros.bags import BagFrame

TOPIC = "/camera/image_raw"
IMAGE = np.zeros((4, 6), np.uint8)


class Track:
    """Headings (rad) at given times; ``None`` elsewhere."""

    description = "test track"
    skipped = 0

    def __init__(self, headings: dict[float, float]) -> None:
        self.headings = headings

    def heading_at(self, t: float) -> float | None:
        return self.headings.get(round(t, 3))


def frame(i: int, image=IMAGE, error: str = "") -> BagFrame:
    return BagFrame(i, 0, i * 1_000_000_000, image, error)


def test_frames_closer_than_the_step_to_a_kept_one_are_left_out() -> None:
    track = Track({float(i): math.radians(h) for i, h in enumerate([0, 4, 12, 358, 25, 348])})
    warnings: list[str] = []
    kept, skipped = select_frames([frame(i) for i in range(6)], track, MapOptions(TOPIC, "tf", step_deg=10), warnings.append)
    assert [round(math.degrees(k.heading)) for k in kept] == [0, 12, 25, 348]
    assert kept[1].name == f"{TOPIC}#2@2.000000"
    assert skipped == 0 and warnings == []


def test_step_zero_keeps_every_frame_with_a_heading() -> None:
    track = Track({0.0: 0.0, 1.0: 0.0, 2.0: 0.0})
    kept, skipped = select_frames([frame(i) for i in range(3)], track, MapOptions(TOPIC, "tf", step_deg=0), print)
    assert len(kept) == 3 and skipped == 0


def test_frames_without_image_or_heading_are_skipped_and_reported() -> None:
    track = Track({0.0: 0.0, 1.0: 1.0})
    warnings: list[str] = []
    frames = [frame(0), frame(1, None, "frame 1: undecodable"), frame(2)]
    kept, skipped = select_frames(frames, track, MapOptions(TOPIC, "tf", max_gap=0.5), warnings.append)
    assert len(kept) == 1 and skipped == 2
    assert warnings[0] == "frame 1: undecodable"
    assert "frame 2 (t=2.000 s): no heading from test track within 0.5 s" in warnings[1]


def test_a_negative_step_is_refused() -> None:
    with pytest.raises(ViscompassError, match="--step-deg"):
        MapOptions(TOPIC, "tf", step_deg=-1)


@pytest.fixture(scope="module")
def camera() -> CameraModel:
    return CameraModel.from_fov(320, 240, 70.0)


@pytest.fixture(scope="module")
def frames(panorama, camera) -> list[Frame]:
    return rendered_frames(panorama, camera, headings_deg(8, step=45.0), dt=0.5)


def test_the_map_of_a_bag_has_its_frames_at_the_tf_headings(tmp_path, frames, camera) -> None:
    bag = write_bag(tmp_path / "rec.mcap", frames, camera, fmt="mcap")
    infos: list[str] = []
    result = build_bag_map(bag, create_detector("orb", 500), options=MapOptions(TOPIC, "tf", step_deg=10), info=infos.append)
    assert result.frames == 8 and result.skipped == 0 and result.track_skipped == 0
    assert len(result.fmap.images) == 8 and len(result.fmap) > 100
    got = sorted(round(math.degrees(img.heading) % 360.0) for img in result.fmap.images)
    assert got == sorted(round(h) % 360 for h in headings_deg(8, step=45.0))
    assert infos == [f"camera from /camera/camera_info: 320x240, hfov {camera.hfov_deg:.1f} deg"]


def test_without_camera_info_the_camera_comes_from_the_callback(tmp_path, frames, camera) -> None:
    bag = write_bag(tmp_path / "nocam.mcap", frames[:3], None, fmt="mcap")
    with pytest.raises(BagError, match="no camera for /camera/image_raw"):
        build_bag_map(bag, create_detector("orb", 500), options=MapOptions(TOPIC, "tf", step_deg=0))
    sizes: list[tuple[int, int]] = []

    def explicit(size: tuple[int, int]) -> CameraModel:
        sizes.append(size)
        return CameraModel.from_fov(size[0], size[1], 60.0)

    result = build_bag_map(
        bag, create_detector("orb", 500), options=MapOptions(TOPIC, "tf", step_deg=0), camera_for_size=explicit
    )
    assert sizes == [(320, 240)] and result.frames == 3
    assert result.fmap.cameras[0].hfov_deg == pytest.approx(60.0)


def test_a_map_from_a_moving_head_keeps_each_frames_attitude(tmp_path, panorama) -> None:
    from viscompass.absolute import AbsoluteCompass
    from viscompass.camera import CameraMount
    from viscompass.geometry import angle_diff
    from viscompass.synthetic.panorama import render_view

    camera = CameraModel.from_fov(200, 150, 70.0)
    base = [45.0 * i for i in range(8)]
    head = [(math.radians(30.0 if i % 2 else -30.0), math.radians(5.0 * (i % 4))) for i in range(8)]
    frames = [
        Frame(0.5 * i, render_view(panorama, camera.with_mount(CameraMount(*hd)), math.radians(h)), math.radians(h))
        for i, (h, hd) in enumerate(zip(base, head))
    ]
    bag = write_bag(tmp_path / "head.mcap", frames, camera, fmt="mcap", head=head, head_gap=(2.9, 3.1))  # frame 6 at 3.0 s
    warnings: list[str] = []
    options = MapOptions(TOPIC, "tf", step_deg=0, mount_from_tf=True, base_frame="base_link")
    result = build_bag_map(bag, create_detector("orb", 500), options=options, warn=warnings.append)
    assert (result.frames, result.skipped) == (7, 1) and "frame 6" in warnings[0]
    camera_headings = [math.degrees(i.heading) for i in result.fmap.images[:3]]
    assert camera_headings == pytest.approx([(b + math.degrees(hd[0])) % 360 for b, hd in zip(base[:3], head[:3])], abs=1e-6)
    pitches = sorted({round(math.degrees(i.attitude[0] if i.attitude else 0.0), 6) for i in result.fmap.images})
    assert pitches == [0.0, 5.0, 10.0, 15.0]
    compass = AbsoluteCompass(result.fmap, camera=camera)  # a level, unpanned query at a heading between the frames
    p = compass.predict(render_view(panorama, camera, math.radians(100.0)))
    assert abs(math.degrees(float(angle_diff(p.heading, math.radians(100.0))))) < 2.0
