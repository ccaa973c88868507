"""The README and docs/ are a front door that stays true: the first screen, the length, the links,
no references users cannot follow, and the "With your own robot" recipe run command by command on
rendered frames standing in for the webcam."""

from __future__ import annotations

import io
import math
import re
import shlex
from pathlib import Path

import cv2
import pytest

from viscompass.cli import main
from viscompass.synthetic.panorama import render_view

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
#: docs pages other work adds; linked from the README before they arrive.
ARRIVING = {"docs/ros2-interop.md", "docs/moving-head.md", "docs/survey-flights.md", "docs/sweeps.md"}
RECORDED = [22.5 * k for k in range(16)]


def _section(title: str) -> str:
    start = README.index(f"## {title}\n")
    end = README.find("\n## ", start + 1)
    return README[start : end if end > 0 else None]


def _commands(text: str) -> list[list[str]]:
    block = re.search(r"```bash\n(.*?)```", text, re.S)
    assert block, "no bash block"
    return [shlex.split(line, comments=True) for line in block.group(1).splitlines() if line.startswith("viscompass ")]


def test_the_first_screen_says_what_it_is_shows_the_picture_and_the_three_commands():
    first = "\n".join(README.splitlines()[:60])
    assert "which way it is facing" in first and "![" in first and "docs/images/hall_view.jpg" in first
    for command in ("pip install -e", "python -m pytest -q", "viscompass demo"):
        assert command in first, command
    assert re.search(r"install: about \d+ minutes", first) and re.search(r"tests: about \d+ minutes", first)
    assert len(README.splitlines()) < 250


def test_every_local_link_resolves_except_the_pages_still_to_come():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for page in pages:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text(encoding="utf-8")):
            if target.startswith(("http://", "https://")):
                continue
            path = (page.parent / target).resolve()
            name = path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else str(path)
            assert path.exists() or name in ARRIVING, f"{page.name} links to {target}"
    for name in ARRIVING:
        assert f"({name})" in README, name


def test_no_references_users_cannot_follow():
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = page.read_text(encoding="utf-8")
        assert not re.search(r"\bthe issue\b|issue #?\d|\bcommit `?[0-9a-f]{7}", text, re.I), page.name
        assert "shared/data" not in text.replace("../shared/data", "shared/data") or page.name == "development.md", page.name
        assert "../shared" not in text, page.name


def test_the_demo_table_in_the_readme_has_the_columns_the_demo_prints():
    from viscompass.evaluation.demo import DEMO_GRID, DEMO_HEADINGS, demo_views

    table = re.search(r"```text\n(run .*?)```", _section("Try it: three commands"), re.S)
    assert table, "the demo's table is missing"
    head = table.group(1).splitlines()[0].split()
    assert head == ["run", "n", "TP", "FP", "AUC", "median", "err", "p90", "err", "≤10°", "≤45°", "side", "acc", "fps"]
    views = demo_views(DEMO_GRID, DEMO_HEADINGS) - DEMO_HEADINGS
    assert f"on {views} views" in README and all(f" {views} " in row for row in table.group(1).splitlines()[2:])


@pytest.fixture
def webcam(tmp_path, panorama, small_camera):
    """A video of 16 views at the headings typed below, standing in for camera 0."""
    path = tmp_path / "webcam.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (small_camera.width, small_camera.height))
    assert writer.isOpened()
    for heading in RECORDED:
        writer.write(render_view(panorama, small_camera, math.radians(heading)))
    writer.release()
    return path


def test_the_with_your_own_robot_recipe_runs_as_written(webcam, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    commands = _commands(_section("With your own robot"))
    assert [c[1] for c in commands] == ["live", "map", "predict", "live"]
    outputs = []
    for command in commands:
        args = [str(webcam) if a == "0" and command[i - 1] == "--source" else a for i, a in enumerate(command)][1:]
        if "--record" in args:
            monkeypatch.setattr("sys.stdin", io.StringIO("".join(f"{h:g}\n" for h in RECORDED) + "q\n"))
        assert main(["-q", *args]) == 0, args
        outputs.append(capsys.readouterr().out.splitlines())
    assert (tmp_path / "my-robot" / "field.vcmap").is_file()
    checked = outputs[2]  # step 3: predict gives back the typed headings
    assert checked[0].startswith("file,heading_deg,confidence") and len(checked) == 1 + len(RECORDED)
    for line, truth in zip(checked[1:], RECORDED):
        name, heading, confidence = line.split(",")[:3]
        assert abs((float(heading) - truth + 180) % 360 - 180) < 3.0 and float(confidence) > 0.5, line
    live = outputs[3]  # step 4: one CSV line per frame
    assert live[0] == "frame,t,heading_deg,confidence,p_opponent_half,matches" and len(live) == 1 + len(RECORDED)
