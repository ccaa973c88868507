"""``viscompass.ros.record``: recording mode on a fake transport (no DDS), keys and triggers to a saved map."""

from __future__ import annotations

import math
import threading

import pytest

from tests.support.messages import image_message_of
from viscompass.absolute import load_map
from viscompass.cli import main
from viscompass.errors import ViscompassError
from viscompass.io.dataset import load_dataset
from viscompass.ros import NodeParams, Recorder, record_map
from viscompass.ros.record import captures_dir
from viscompass.synthetic.panorama import render_view


def test_keys_capture_at_given_headings_until_q(tmp_path, panorama, small_camera) -> None:
    view = render_view(panorama, small_camera, 0.0)
    offered = threading.Event()
    seen: list[int] = []

    def keys():
        assert offered.wait(10)
        yield from ("90\n", "oops\n", "180\n", "q\n", "270\n")

    def transport(recorder, params, domain, stop, warn) -> None:
        seen.append(domain)
        recorder.offer(image_message_of(view, (10, 0)))
        offered.set()
        assert stop.wait(10)  # set by the q key

    warnings: list[str] = []
    infos: list[str] = []
    out = tmp_path / "rec.vcmap"
    result = record_map(
        out, NodeParams(), 7, camera=small_camera, keys=keys(), transport=transport, warn=warnings.append, info=infos.append
    )
    assert seen == [7] and result.output == out and result.frames == 2 and result.features == len(result.fmap) > 0
    assert warnings == ["'oops' is not a heading in degrees; press Enter for the tf heading, q to quit"]
    assert infos[0].startswith(f"recording {out}: Enter (or /visual_compass/capture)")
    assert infos[1:3] == ["captured capture_0000 at 90.0 deg", "captured capture_0001 at 180.0 deg"]
    assert infos[3:] == [f"the captured frames stay in {tmp_path / 'rec.captures'}"]
    saved = load_map(out)
    assert [round(math.degrees(image.heading)) for image in saved.images] == [90, 180]
    assert saved.build_options["compacted"]


def test_topic_triggers_when_the_keys_end(tmp_path, panorama, small_camera) -> None:
    view = render_view(panorama, small_camera, 0.0)

    def transport(recorder, params, domain, stop, warn) -> None:
        assert not stop.wait(0.2)  # the keys ended without q: still recording
        recorder.offer(image_message_of(view, (10, 0)))
        assert recorder.capture(math.radians(45.0))
        stop.set()

    result = record_map(tmp_path / "r.vcmap", NodeParams(), hfov_deg=70.0, keep_duplicates=True, keys=[], transport=transport)
    assert result.frames == 1 and not result.fmap.build_options.get("compacted")
    assert result.fmap.cameras[0].width == small_camera.width and result.fmap.cameras[0].hfov_deg == pytest.approx(70.0)


def test_nothing_captured_writes_nothing(tmp_path) -> None:
    stop = threading.Event()
    stop.set()
    with pytest.raises(ViscompassError, match="no frame was captured"):
        record_map(tmp_path / "r.vcmap", NodeParams(), stop=stop, transport=lambda *_a: None)
    assert not (tmp_path / "r.vcmap").exists()


def test_non_finite_headings_are_refused_from_keys_and_topics(tmp_path, panorama, small_camera) -> None:
    view = render_view(panorama, small_camera, 0.0)
    offered = threading.Event()

    def keys():
        assert offered.wait(10)
        yield from ("nan\n", "inf\n", "90\n", "q\n")

    def transport(recorder, params, domain, stop, warn) -> None:
        recorder.offer(image_message_of(view, (10, 0)))
        assert not recorder.capture(math.inf) and not recorder.capture(math.nan)  # capture_heading topic
        offered.set()
        assert stop.wait(10)

    warnings: list[str] = []
    out = tmp_path / "rec.vcmap"
    result = record_map(out, NodeParams(), camera=small_camera, keys=keys(), transport=transport, warn=warnings.append)
    assert result.frames == 1
    assert [round(math.degrees(image.heading)) for image in load_map(out).images] == [90]
    assert sum("not a finite angle" in w for w in warnings) == 2
    assert sum("is not a heading in degrees" in w for w in warnings) == 2


def test_a_map_with_a_non_finite_heading_is_not_saved(tmp_path, panorama, small_camera) -> None:
    view = render_view(panorama, small_camera, 0.0)

    def transport(recorder, params, domain, stop, warn) -> None:
        recorder.captured.append(("capture_0000", math.nan, view))  # past capture()'s checks

    out = tmp_path / "rec.vcmap"
    with pytest.raises(ViscompassError, match="non-finite heading"):
        record_map(out, NodeParams(), camera=small_camera, transport=transport)
    assert not out.exists()


def test_each_capture_is_saved_at_once_and_a_failed_build_can_be_redone(tmp_path, panorama, small_camera, monkeypatch) -> None:
    views = [render_view(panorama, small_camera, math.radians(h)) for h in (0.0, 120.0)]
    out = tmp_path / "rec.vcmap"
    captures = tmp_path / "rec.captures"
    assert captures_dir(out) == captures and captures_dir(tmp_path / "rec") == captures

    def transport(recorder, params, domain, stop, warn) -> None:
        for k, (view, heading) in enumerate(zip(views, (0.0, 120.0))):
            recorder.offer(image_message_of(view, (10 + k, 0)))
            assert recorder.capture(math.radians(heading))
            entries = load_dataset(captures).entries  # on disk as soon as captured
            assert [(e.file, round(e.heading_deg)) for e in entries][-1] == (f"capture_{k:04d}.png", heading)

    def crash(self):
        raise KeyboardInterrupt  # e.g. Ctrl-C or a crash during the long build

    monkeypatch.setattr(Recorder, "build", crash)
    warnings: list[str] = []
    with pytest.raises(KeyboardInterrupt):
        record_map(out, NodeParams(), hfov_deg=70.0, transport=transport, warn=warnings.append)
    assert not out.exists()
    assert warnings == [
        f"the map was not saved; the captured frames are kept in {captures}: "
        f"rebuild with 'viscompass map build {captures} -o {out}'"
    ]
    assert sorted(p.name for p in captures.iterdir()) == ["camera.yaml", "capture_0000.png", "capture_0001.png", "index.csv"]
    assert (captures / "index.csv").read_text().splitlines()[0] == "file,heading_deg"
    assert main(["-q", "map", "build", str(captures), "-o", str(out)]) == 0
    rebuilt = load_map(out)
    assert [round(math.degrees(i.heading)) for i in rebuilt.images] == [0, 120]
    assert rebuilt.cameras[0].hfov_deg == pytest.approx(70.0)
    # recording again to the same output does not overwrite the kept frames
    with pytest.raises(ViscompassError, match="already holds the captures"):
        record_map(out, NodeParams(), hfov_deg=70.0, transport=transport)
