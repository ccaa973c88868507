"""Running the command line in-process and checking what a user sees: one error line, exit code 2."""

from __future__ import annotations

import csv
import os
import shutil
from pathlib import Path

import pytest

from tests.support.datasets import camera_yaml
from viscompass.camera import CameraModel
from viscompass.cli import main


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """``main(argv)`` in-process (quiet, so no progress bars): exit code, stdout, stderr."""
    capsys.readouterr()
    code = main(["-q", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_user_error(code: int, err: str, *phrases: str) -> str:
    """Exit code 2, exactly one ``viscompass: error:`` line naming the problem, no traceback."""
    assert code == 2, err
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("viscompass: error: ")]
    assert len(errors) == 1, f"expected one error line, got:\n{err}"
    message = errors[0]
    for phrase in phrases:
        assert phrase.lower() in message.lower(), f"{phrase!r} not in {message!r}"
    return message


def assert_warned(code: int, err: str, name: str, *phrases: str) -> str:
    """Exit code 2 after a batch: a warning line naming ``name`` and the problem, no traceback."""
    assert code == 2, err
    assert "Traceback" not in err, err
    assert "viscompass: error:" not in err, err
    hits = [line for line in err.splitlines() if line.startswith("viscompass: warning: ") and name in line]
    assert hits, f"no warning naming {name!r} in:\n{err}"
    for phrase in phrases:
        assert phrase.lower() in hits[0].lower(), f"{phrase!r} not in {hits[0]!r}"
    return hits[0]


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def angle_diff_deg(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def listing(folder: Path) -> list[str]:
    return sorted(os.listdir(folder))


def build_map_file(dataset: Path, out: Path, detector: str) -> Path:
    """``viscompass map build DATASET -o OUT --detector DETECTOR``, which must succeed."""
    code = main(["-q", "map", "build", str(dataset), "-o", str(out), "--detector", detector])
    assert code == 0 and out.is_file()
    return out


CAMERA = CameraModel.from_fov(320, 240, 70.0)


QUERY_HEADINGS = (10.0, 100.0, 200.0)


def make_dataset(root: Path, source: Path, index_text: str | None, camera: bool = True, n: int = 3) -> Path:
    """A dataset folder with ``n`` images copied from ``source`` and the given ``index.csv``."""
    root.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        shutil.copyfile(source / f"{i:04d}.png", root / f"{i:04d}.png")
    if index_text is not None:
        (root / "index.csv").write_text(index_text)
    if camera:
        (root / "camera.yaml").write_text(camera_yaml(CAMERA))
    return root


GOOD_INDEX = "file,heading_deg\n0000.png,0\n0001.png,22.5\n0002.png,45\n"


BETWEEN = [22.5 * i + 11.25 for i in range(0, 16, 3)]
