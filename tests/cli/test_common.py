"""``viscompass.cli.common``: progress as plain log lines when stderr is not a terminal."""

from __future__ import annotations

from viscompass.cli.common import CliContext, log_progress


def test_progress_to_a_log_is_plain_lines_with_an_eta(capsys):
    # pytest's captured stderr is not a terminal, as with 2>log.txt
    assert list(CliContext().progress(range(20), "render hall", 20)) == list(range(20))
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 10 and lines[0].startswith("render hall: 2/20 (10%), ETA 0:0")
    assert lines[-1].startswith("render hall: 20/20 (100%), ETA 0:00")
    assert not any("\r" in line or "\x1b" in line for line in lines)


def test_quiet_progress_and_unknown_totals(capsys):
    assert list(CliContext(quiet=True).progress(range(3), "x", 3)) == [0, 1, 2]
    assert capsys.readouterr().err == ""
    assert list(log_progress(iter("ab"), "frames", None)) == ["a", "b"]
    assert capsys.readouterr().err == "frames: 2 done\n"
    assert list(log_progress(range(3), "few", 3)) == [0, 1, 2]  # fewer items than steps: one line each
    assert len(capsys.readouterr().err.splitlines()) == 3
