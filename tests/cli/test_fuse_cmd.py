"""``viscompass fuse`` end to end on CSV files."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from tests.support.cli import assert_user_error, run


@pytest.fixture
def streams(tmp_path):
    rng = np.random.default_rng(0)
    truth = lambda t: 30.0 + 10.0 * t  # noqa: E731  deg, turning at 10 deg/s
    with open(tmp_path / "abs.csv", "w") as f:
        f.write("frame,t,heading_deg,confidence,p_opponent_half,matches,heading_std_deg\n")  # `live` + a std column
        for k in range(51):
            t = 0.2 * k
            heading = (truth(t) + rng.normal(0, 2) + (180.0 if k == 20 else 0.0)) % 360  # one confident outlier
            f.write(f"{k},{t:.3f},{heading:.3f},0.9,0.5,80,2.0\n")
        f.write("51,10.4,,0.0,0.5,0,\n")  # no answer
    with open(tmp_path / "imu.csv", "w") as f:
        f.write("t,wz_rad_s\n")
        for k in range(1041):
            f.write(f"{k * 0.01:.3f},{math.radians(10.0 + 0.1) + rng.normal(0, 0.003):.6f}\n")
    with open(tmp_path / "track.csv", "w") as f:
        f.write("frame,t,yaw_deg,confidence\n")
        for k in range(313):
            f.write(f"{k},{k / 30:.5f},{10.0 * k / 30:.4f},1.0\n")
    return tmp_path, truth


def read(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_fuse_absolute_and_gyro(streams, capsys):
    root, truth = streams
    code, _, err = run(
        capsys, "fuse", "--absolute", str(root / "abs.csv"), "--gyro", str(root / "imu.csv"), "-o", str(root / "fused.csv")
    )
    assert code == 0, err
    rows = read(root / "fused.csv")
    assert list(rows[0]) == ["t", "heading_deg", "heading_std_deg", "flip_probability", "yaw_variance_rad2", "gyro_bias_deg_s"]
    assert len(rows) == 51  # one per fix with a heading
    errors = [abs((float(r["heading_deg"]) - truth(float(r["t"])) + 180) % 360 - 180) for r in rows]
    assert np.median(errors) < 1.5 and max(errors[15:]) < 3.0  # the outlier at t=4 s does not pull it
    assert (
        float(rows[-1]["gyro_bias_deg_s"]) != 0.0 and rows[-1]["heading_std_deg"]
    )  # columns are filled (the bias is tested over 60 s)


def test_fuse_with_relative_track_at_a_fixed_rate(streams, capsys):
    root, truth = streams
    code, out, err = run(
        capsys, "fuse", "--absolute", str(root / "abs.csv"), "--relative", str(root / "track.csv"), "--rate", "2"
    )
    assert code == 0, err
    rows = list(csv.DictReader(out.splitlines()))
    assert len(rows) == 21 and float(rows[1]["t"]) == pytest.approx(0.5)
    assert abs((float(rows[-1]["heading_deg"]) - truth(10.0) + 180) % 360 - 180) < 1.5


@pytest.mark.parametrize(
    "content, extra, phrase",
    [
        ("t,heading\n0,1\n", [], "lacks the column"),
        ("t,heading_deg,confidence\n1,10,0.5\n0,20,0.5\n", [], "sort the file by time"),
        ("t,heading_deg,confidence\n0,10,1.5\n", [], "not in [0, 1]"),
        ("t,heading_deg,confidence\n0,,0\n", [], "no fix with a heading"),
        ("t,heading_deg,confidence\n0,10,0.5\n", ["--rate", "0"], "--rate"),
        ("t,heading_deg,confidence\n0,10,0.5\n", ["--gyro-noise", "-1"], "--gyro-noise"),
    ],
)
def test_bad_input_is_one_line(tmp_path, capsys, content, extra, phrase):
    (tmp_path / "a.csv").write_text(content)
    code, _, err = run(capsys, "fuse", "--absolute", str(tmp_path / "a.csv"), *extra)
    assert_user_error(code, err, phrase)


def test_gyro_file_needs_a_rate_column(tmp_path, capsys):
    (tmp_path / "a.csv").write_text("t,heading_deg,confidence\n0,10,0.5\n")
    (tmp_path / "g.csv").write_text("t,rate\n0,1\n")
    code, _, err = run(capsys, "fuse", "--absolute", str(tmp_path / "a.csv"), "--gyro", str(tmp_path / "g.csv"))
    assert_user_error(code, err, "wz_deg_s or wz_rad_s")


def test_a_bag_run_relative_csv_with_gaps_is_accepted(streams, capsys):
    root, truth = streams
    rows = ["frame,t,yaw_deg,confidence,yaw_std_deg"]  # what bag run --relative writes
    for k in range(313):
        rows.append(f"{k},{k / 30:.5f},,0.000," if k == 100 else f"{k},{k / 30:.5f},{10.0 * k / 30:.4f},0.9,0.01")
    (root / "bagrel.csv").write_text("\n".join(rows) + "\n")
    code, out, err = run(capsys, "fuse", "--absolute", str(root / "abs.csv"), "--relative", str(root / "bagrel.csv"))
    assert code == 0, err
    last = list(csv.DictReader(out.splitlines()))[-1]
    assert abs((float(last["heading_deg"]) - truth(float(last["t"])) + 180) % 360 - 180) < 1.5


def test_streams_on_different_clocks_are_refused(streams, tmp_path, capsys):
    root, _ = streams
    (tmp_path / "late.csv").write_text("t,wz_deg_s\n1700000000,0\n1700000001,0\n")
    code, _, err = run(capsys, "fuse", "--absolute", str(root / "abs.csv"), "--gyro", str(tmp_path / "late.csv"))
    assert_user_error(code, err, "do not overlap", "one clock")
