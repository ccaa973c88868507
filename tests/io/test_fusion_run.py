"""``viscompass.io.fusion_run``: the heading filter over CSV files, without the CLI."""

from __future__ import annotations

import math

import pytest

from viscompass.errors import ViscompassError
from viscompass.io import fuse_files


@pytest.fixture
def files(tmp_path):
    fixes = tmp_path / "abs.csv"
    rows = "".join(f"{0.5 * k:.1f},{(20.0 + 5.0 * k) % 360:.1f},0.9\n" for k in range(21))
    fixes.write_text("t,heading_deg,confidence\n" + rows)
    gyro = tmp_path / "gyro.csv"
    gyro.write_text("t,wz_deg_s\n" + "".join(f"{0.1 * k:.1f},10.0\n" for k in range(101)))
    relative = tmp_path / "track.csv"
    relative.write_text("frame,t,yaw_deg,confidence\n" + "".join(f"{k},{0.1 * k:.1f},{1.0 * k:.1f},1.0\n" for k in range(101)))
    return tmp_path, fixes, gyro, relative


def _error(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def test_fusion_at_every_fix_follows_the_turn(files):
    _, fixes, gyro, relative = files
    run = fuse_files(fixes, gyro=gyro, relative=relative)
    assert (run.fixes, run.gyro, run.relative) == (21, 101, 101)
    assert len(run.beliefs) == 21
    last = run.beliefs[-1]
    assert last.heading is not None and _error(math.degrees(last.heading), 120.0) < 3.0


def test_a_rate_gives_a_regular_grid(files):
    _, fixes, gyro, _ = files
    run = fuse_files(fixes, gyro=gyro, rate=4.0)
    assert len(run.beliefs) == 41 and run.relative == 0


@pytest.mark.parametrize(
    ("options", "phrase"),
    [
        ({"gyro_noise": -1.0}, "--gyro-noise -1.0 must be a non-negative number"),
        ({"kidnap_rate": math.nan}, "--kidnap-rate nan must be"),
        ({"rate": 0.0}, "--rate 0.0 must be a positive frequency"),
        ({"rate": 1e9}, "more than 10 million rows"),
    ],
)
def test_bad_settings_are_refused(files, options, phrase):
    _, fixes, gyro, _ = files
    with pytest.raises(ViscompassError, match=phrase.replace("(", r"\(")):
        fuse_files(fixes, gyro=gyro, **options)


def test_no_fix_and_other_clocks_are_refused(files):
    root, fixes, gyro, _ = files
    empty = root / "empty.csv"
    empty.write_text("t,heading_deg,confidence\n1.0,,0.0\n")
    with pytest.raises(ViscompassError, match="has no fix with a heading"):
        fuse_files(empty)
    late = root / "late.csv"
    late.write_text("t,wz_deg_s\n100.0,1.0\n101.0,1.0\n")
    with pytest.raises(ViscompassError, match="the gyro times .* do not overlap"):
        fuse_files(fixes, gyro=late)
