"""``viscompass sweep`` end to end in process, and ``--workers`` of ``eval``."""

from __future__ import annotations

import pytest

from tests.support.cli import assert_user_error, run
from tests.support.sweeps import results, write_spec, write_test_set


@pytest.fixture(scope="module")
def spec(tmp_path_factory, panorama, small_camera, small_map_dataset):
    root = tmp_path_factory.mktemp("sweepcli")
    test_set = write_test_set(root / "test", panorama, small_camera)
    return write_spec(root / "spec.yaml", small_map_dataset, test_set, grid="  features: 200\n  ratio: [0.7, 0.8]\n")


def test_sweep_writes_the_table_and_the_report_and_resumes(tmp_path, capsys, spec):
    out = tmp_path / "out"
    code, _, err = run(capsys, "sweep", str(spec), "-o", str(out), "--workers", "0")
    assert code == 0, err
    assert len(results(out / "results.csv")) == 2 and (out / "report.html").is_file()
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("cells/*/metrics.json")}
    assert len(stamps) == 2
    code, _, err = run(capsys, "sweep", str(spec), "-o", str(out), "--workers", "0")
    assert code == 0, err
    assert {p: p.stat().st_mtime_ns for p in out.glob("cells/*/metrics.json")} == stamps  # reused, not recomputed


def test_a_bad_spec_is_one_error_line(tmp_path, capsys):
    bad = tmp_path / "spec.yaml"
    bad.write_text("datasets: [{map_set: m, test_set: t}]\ngrid: {estimator: [best]}\n")
    assert_user_error(
        *run(capsys, "sweep", str(bad), "-o", str(tmp_path / "o"))[::2], "grid.estimator", "'best'", "default, seed"
    )
    code, _, err = run(capsys, "sweep", str(bad), "-o", str(tmp_path / "o"), "--workers", "-1")
    assert_user_error(code, err, "--workers -1", "give 0")


def test_a_failed_cell_gives_exit_2_and_the_others_are_written(tmp_path, capsys, spec, small_map_dataset):
    text = spec.read_text().replace("  ratio: [0.7, 0.8]\n", "")
    text = text.replace(
        "datasets:\n", f"datasets:\n  - {{name: gone, map_set: {small_map_dataset}, test_set: {tmp_path / 'no'}}}\n"
    )
    (tmp_path / "spec.yaml").write_text(text)
    code, _, err = run(capsys, "sweep", str(tmp_path / "spec.yaml"), "-o", str(tmp_path / "out"), "--workers", "0")
    assert code == 2 and "Traceback" not in err and err.count(") failed: dataset folder") == 1, err
    statuses = [r["status"] for r in results(tmp_path / "out" / "results.csv")]
    assert statuses == ["failed", "ok"]


def test_eval_and_sweep_take_workers_or_scheduler_not_both(tmp_path, capsys, spec):
    with pytest.raises(SystemExit) as info:
        run(capsys, "sweep", str(spec), "-o", str(tmp_path), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1")
    assert info.value.code == 2 and "not allowed with argument" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        run(capsys, "eval", "--map-set", "m", "--test-set", "t", "-o", str(tmp_path), "--workers", "x")
    assert info.value.code == 2 and "invalid int value" in capsys.readouterr().err
