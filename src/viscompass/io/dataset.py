"""Absolute dataset folders (``docs/conventions.md``, "Files").

A folder holds ``index.csv`` with a header containing ``file`` and ``heading_deg`` (degrees,
counter-clockwise from the field's +x axis), optional ``x,y`` (metres, field frame), optional
``pitch_deg,roll_deg`` (the camera's attitude for that image: pitch > 0 looks down, roll > 0 puts
the right side down, REP 103) and ``z`` (the camera's height, metres), and any other columns;
image paths are relative to the folder; an optional ``camera.yaml`` lies beside it.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

from ..absolute.feature_map import MapView
from ..atomic import atomic_writer
from ..errors import DatasetError, ViscompassError
from ..images import read_image
from .csv_rows import parse_csv, read_csv_text

if TYPE_CHECKING:
    from ..absolute.feature_map import MapView

INDEX_NAME = "index.csv"
CAMERA_NAME = "camera.yaml"
#: Optional per-image columns: the camera's attitude (degrees) and height (metres).
ATTITUDE_COLUMNS = ("pitch_deg", "roll_deg", "z")


@dataclass(frozen=True)
class DatasetEntry:
    """One row of ``index.csv``."""

    file: str
    path: Path
    heading_deg: float | None
    x: float | None = None
    y: float | None = None
    extra: dict[str, str] = field(default_factory=dict)
    pitch_deg: float | None = None  # the camera's attitude for this image (> 0 looks down)
    roll_deg: float | None = None  # > 0 puts the right side down
    z: float | None = None  # camera height (m)

    @property
    def attitude(self) -> tuple[float, float] | None:
        """``(pitch, roll)`` in radians when the row gives a pitch (a missing roll is 0)."""
        if self.pitch_deg is None:
            return None
        return math.radians(self.pitch_deg), math.radians(self.roll_deg or 0.0)


@dataclass(frozen=True)
class Dataset:
    """A dataset folder: its entries and optional camera file."""

    root: Path
    entries: tuple[DatasetEntry, ...]

    @property
    def camera_file(self) -> Path | None:
        path = self.root / CAMERA_NAME
        return path if path.exists() or path.is_symlink() else None  # a FIFO or a broken link: refused when read

    def __len__(self) -> int:
        return len(self.entries)


def _optional_float(value: str | None, column: str, where: str) -> float | None:
    if value is None or value.strip() == "":
        return None
    try:
        number = float(value)
    except ValueError:
        raise DatasetError(f"{where}: {column} {value!r} is not a number") from None
    if not math.isfinite(number):
        raise DatasetError(f"{where}: {column} {value!r} is not a finite number")
    return number


def load_dataset(root: str | Path, require_heading: bool = True) -> Dataset:
    """Read a dataset folder's ``index.csv``, checking its columns and numbers.

    With ``require_heading`` every row needs a heading (map building); without it the heading
    column may be missing or empty (prediction of unlabelled images). The images are checked
    when they are read: a missing or unreadable one is a bad item that a batch reports and
    goes past, not a reason to refuse the whole folder.
    """
    root = Path(root)
    if not root.exists():
        raise DatasetError(f"dataset folder {root} does not exist; check the path")
    if not root.is_dir():
        raise DatasetError(f"{root} is not a folder; give a dataset folder holding {INDEX_NAME}")
    index = root / INDEX_NAME
    if not index.exists() and not index.is_symlink():
        raise DatasetError(f"{root} has no {INDEX_NAME}; create one with the header 'file,heading_deg'")
    text = read_csv_text(index, "index", "give a UTF-8 CSV with the header 'file,heading_deg'")
    columns, rows = parse_csv(text, index, "index", strip_header=True)
    needed = ["file"] + (["heading_deg"] if require_heading else [])
    missing = [c for c in needed if c not in columns]
    if missing:
        raise DatasetError(f"{index}: missing column {', '.join(missing)}; the header must contain 'file,heading_deg'")
    entries: list[DatasetEntry] = []
    for line_no, row in rows:
        where = f"{index} line {line_no}"
        if None in row:
            raise DatasetError(f"{where}: more values than header columns")
        name = (row.get("file") or "").strip()
        if not name:
            raise DatasetError(f"{where}: empty file name")
        heading = _optional_float(row.get("heading_deg"), "heading_deg", where)
        if require_heading and heading is None:
            raise DatasetError(f"{where}: heading_deg is empty; every map image needs a heading")
        x = _optional_float(row.get("x"), "x", where)
        y = _optional_float(row.get("y"), "y", where)
        if (x is None) != (y is None):
            raise DatasetError(f"{where}: give both x and y or neither")
        pitch, roll, z = (_optional_float(row.get(c), c, where) for c in ATTITUDE_COLUMNS)
        if pitch is not None and not -90.0 <= pitch <= 90.0:
            raise DatasetError(f"{where}: pitch_deg {pitch} is out of range; give -90 to 90 degrees (> 0 looks down)")
        if roll is not None and not -180.0 <= roll <= 180.0:
            raise DatasetError(f"{where}: roll_deg {roll} is out of range; give -180 to 180 degrees")
        if roll is not None and pitch is None:
            raise DatasetError(f"{where}: roll_deg without pitch_deg; give the camera's pitch too (0 for level)")
        if "\x00" in name:
            raise DatasetError(f"{where}: the file name {name!r} contains a NUL byte; fix the row")
        path = _resolved(root / name)
        known = ("file", "heading_deg", "x", "y", *ATTITUDE_COLUMNS)
        extra = {k: v for k, v in row.items() if k not in known and v is not None}
        entries.append(DatasetEntry(name, path, heading, x, y, extra, pitch, roll, z))
    if not entries:
        raise DatasetError(f"{index} lists no images; add rows 'file,heading_deg'")
    return Dataset(root=root, entries=tuple(entries))


def _resolved(path: Path) -> Path:
    """``path`` resolved; as given when it cannot be (a symbolic link loop): reading the image
    then reports it as a bad item, without refusing the whole folder."""
    try:
        return path.resolve()
    except (OSError, RuntimeError):  # RuntimeError: a link loop before Python 3.13
        return path.absolute()


def write_index(root: str | Path, entries: list[DatasetEntry]) -> None:
    """Write ``index.csv`` atomically for ``entries`` (used by recording tools), keeping every
    entry's other columns (``extra``; empty where an entry has none). Headings are written in
    ``[0, 360)``."""

    root = Path(root)
    has_xy = any(e.x is not None for e in entries)
    attitude = [c for c in ATTITUDE_COLUMNS if any(getattr(e, c) is not None for e in entries)]
    extra = list(dict.fromkeys(k for e in entries for k in e.extra))
    header = ["file", "heading_deg"] + (["x", "y"] if has_xy else []) + attitude + extra
    with atomic_writer(root / INDEX_NAME, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(header)
        for e in entries:
            row = [e.file, _heading(e.heading_deg)]
            if has_xy:
                row += [_number(e.x), _number(e.y)]
            row += [_number(getattr(e, c)) for c in attitude]
            writer.writerow(row + [e.extra.get(k, "") for k in extra])


def _heading(value: float | None) -> str:
    """A heading rounded to 1e-9 degrees and wrapped into ``[0, 360)`` after rounding."""
    if value is None:
        return ""
    return _number(round(value, 9) % 360.0)


def _number(value: float | None) -> str:
    """Fixed point to 1e-9, trailing zeros dropped: ``-2``, ``1.5``, ``359.99999999``."""
    if value is None:
        return ""
    text = f"{float(value):.9f}".rstrip("0").rstrip(".")
    return "0" if text == "-0" else text


def map_views(dataset: Dataset) -> list[MapView]:
    """The dataset's images as map views (heading in radians, position and attitude when given), read lazily."""

    return [
        MapView(e.file, math.radians(e.heading_deg or 0.0), partial(read_image, e.path), e.x, e.y, e.attitude, e.z)
        for e in dataset.entries
    ]


def first_image_size(dataset: Dataset) -> tuple[int, int]:
    """(width, height) of the first readable image of ``dataset`` (e.g. for a field of view)."""

    for entry in dataset.entries:
        try:
            image = read_image(entry.path)
        except ViscompassError:
            continue
        return image.shape[1], image.shape[0]
    raise ViscompassError(f"no image in {dataset.root} can be read; check index.csv")
