"""``viscompass.evaluation.batch_runs``: several bags and sequences, one task each, the same
outputs byte for byte as one run each, on the session's Dask cluster and in process."""

from __future__ import annotations

import math

import pytest

from tests.support.bags import Frame, headings_deg, rendered_frames, write_bag
from tests.support.images import nadir_view
from tests.support.sweeps import write_sequence
from viscompass.absolute import AbsoluteCompass
from viscompass.absolute.mapfile import load_map
from viscompass.data import DEFAULT_AERIAL, data_path
from viscompass.errors import BagError, ViscompassError
from viscompass.evaluation import batch_runs
from viscompass.evaluation.batch_runs import outputs_for, run_bags, track_sequences
from viscompass.images import read_image
from viscompass.io.track_run import track_sequence
from viscompass.io.yaw_csv import save_track
from viscompass.ros.bag_run import RunOptions, run_bag
from viscompass.ros.heading_sources import MapHeadingSource, relative_source

pytest.importorskip("rosbags")
TOPIC = "/camera/image_raw"
OPTIONS = RunOptions(image_topic=TOPIC)


@pytest.fixture(scope="module")
def map_bags(tmp_path_factory, panorama, small_camera):
    """Two short bags of views of the panorama (a ROS 1 bag and an mcap rosbag2)."""
    root = tmp_path_factory.mktemp("bags")
    return [
        write_bag(root / "first.bag", rendered_frames(panorama, small_camera, headings_deg(5, 10.0, 40.0)), small_camera, "ros1"),
        write_bag(root / "second", rendered_frames(panorama, small_camera, headings_deg(4, 200.0, 30.0)), small_camera, "mcap"),
    ]


def test_outputs_follow_the_template(tmp_path):
    (tmp_path / "b").mkdir()
    assert outputs_for([tmp_path / "a.bag"], tmp_path / "out.csv", "bag") == [tmp_path / "out.csv"]
    assert outputs_for([tmp_path / "a.bag", tmp_path / "b"], tmp_path / "{name}.tum", "bag") == [
        tmp_path / "a.tum",
        tmp_path / "b.tum",
    ]
    with pytest.raises(ViscompassError, match=r"put \{name\} in -o, e\.g\. -o out/\{name\}\.csv"):
        outputs_for([tmp_path / "a.bag", tmp_path / "b"], tmp_path / "out.csv", "bag")
    with pytest.raises(ViscompassError, match="both named 'a'; give bags with distinct names"):
        outputs_for([tmp_path / "a.bag", tmp_path / "x" / "a.bag"], tmp_path / "{name}.csv", "bag")


def test_bags_on_a_cluster_give_the_serial_csvs_and_a_bad_bag_fails_alone(tmp_path, dask_cluster, map_bags, orb_map_file):
    address, _ = dask_cluster
    source = MapHeadingSource(AbsoluteCompass(load_map(orb_map_file)))
    for bag in map_bags:
        run_bag(bag, tmp_path / f"alone_{batch_runs.input_name(bag)}.csv", source, options=OPTIONS)
    counted: list[int] = []

    def progress(items, desc, total):
        counted.append(total)
        yield from items
        counted.append(-1)

    missing = tmp_path / "missing.bag"
    warnings: list[str] = []
    batch = run_bags(
        [map_bags[0], missing, map_bags[1]],
        tmp_path / "out" / "{name}.csv",
        source,
        options=OPTIONS,
        scheduler=address,
        progress=progress,
        warn=warnings.append,
    )
    assert list(batch.results) == map_bags and list(batch.failed) == [missing] and "missing.bag" in batch.failed[missing]
    assert counted == [9, -1]  # the frames of both bags
    for bag in map_bags:
        name = batch_runs.input_name(bag)
        assert batch.results[bag].frames == {"first": 5, "second": 4}[name] and batch.results[bag].bad == 0
        assert (tmp_path / "out" / f"{name}.csv").read_bytes() == (tmp_path / f"alone_{name}.csv").read_bytes()
    assert warnings == []


def test_each_bag_gets_a_fresh_tracker_and_a_failing_task_fails_alone(tmp_path, monkeypatch):
    photo = read_image(data_path(DEFAULT_AERIAL))
    bags = []
    for name, step in (("turn", 3.0), ("slow", 1.0), ("bad", 2.0)):
        frames = [Frame(k / 30, nadir_view(photo, step * k, dx=2.0 * k), math.radians(step * k)) for k in range(6)]
        bags.append(write_bag(tmp_path / name, frames, None, fmt="sqlite3", tf=False, odom=False))
    for bag in bags[:2]:
        run_bag(bag, tmp_path / f"alone_{bag.name}.csv", relative_source("affine"), options=OPTIONS)
    real = batch_runs.run_bag

    def failing(bag, *args, **kwargs):
        if bag.name == "bad":
            raise BagError(f"{bag} broke")
        return real(bag, *args, **kwargs)

    monkeypatch.setattr(batch_runs, "run_bag", failing)
    batch = run_bags(bags, tmp_path / "out" / "{name}.csv", relative_source("affine"), options=OPTIONS, workers=0)
    assert list(batch.results) == bags[:2] and batch.failed == {bags[2]: f"{bags[2]} broke"}
    for bag in bags[:2]:
        assert (tmp_path / "out" / f"{bag.name}.csv").read_bytes() == (tmp_path / f"alone_{bag.name}.csv").read_bytes()


def test_sequences_on_a_cluster_give_the_serial_tracks_and_a_bad_one_fails_alone(tmp_path, dask_cluster):
    address, _ = dask_cluster
    inputs = [write_sequence(tmp_path / "a", 8) / "frames", write_sequence(tmp_path / "b", 5) / "frames"]
    (tmp_path / "empty").mkdir()
    for k, source in enumerate(inputs):
        save_track(tmp_path / f"alone{k}.csv", track_sequence(source, method="phase").rows)
    with pytest.raises(ViscompassError, match="distinct names"):  # both are called frames
        track_sequences(inputs, tmp_path / "{name}.csv", method="phase")
    renamed = [inputs[0].rename(tmp_path / "a" / "one"), inputs[1].rename(tmp_path / "b" / "two")]
    batch = track_sequences(
        [renamed[0], tmp_path / "empty", renamed[1]], tmp_path / "out" / "{name}.csv", scheduler=address, method="phase"
    )
    assert list(batch.results) == renamed and list(batch.failed) == [tmp_path / "empty"]
    assert [len(batch.results[s].rows) for s in renamed] == [8, 5]
    for k, name in enumerate(("one", "two")):
        assert (tmp_path / "out" / f"{name}.csv").read_bytes() == (tmp_path / f"alone{k}.csv").read_bytes()
    with pytest.raises(ViscompassError, match="give -o"):
        track_sequences(renamed, None)
    with pytest.raises(ViscompassError, match="--debug-video draws one sequence"):
        track_sequences(renamed, tmp_path / "{name}.csv", debug_video=tmp_path / "d.avi")
