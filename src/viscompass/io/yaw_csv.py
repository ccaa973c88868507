"""Relative yaw CSVs (``docs/conventions.md``): ``frame,t,yaw_deg,confidence``.

``yaw_deg`` is unwrapped and 0 at the first frame; ground-truth files share the first three
columns. ``track --initial-heading`` adds ``heading_deg`` in ``[0, 360)``. Reading checks the
header, the numbers and that ``t`` increases.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..atomic import atomic_writer
from ..errors import DatasetError
from .csv_rows import read_csv_rows

COLUMNS = ("frame", "t", "yaw_deg", "confidence")


@dataclass(frozen=True)
class YawRow:
    frame: int
    t: float
    yaw_deg: float
    confidence: float
    heading_deg: float | None = None


def format_track(rows: list[YawRow]) -> str:
    with_heading = any(r.heading_deg is not None for r in rows)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(COLUMNS + (("heading_deg",) if with_heading else ()))
    for r in rows:
        row = [r.frame, f"{r.t:.6f}", f"{r.yaw_deg:.4f}", f"{r.confidence:.3f}"]
        if with_heading:
            row.append("" if r.heading_deg is None else f"{r.heading_deg:.4f}")
        writer.writerow(row)
    return out.getvalue()


def save_track(path: str | Path, rows: list[YawRow]) -> None:
    with atomic_writer(path, "w", newline="") as handle:
        handle.write(format_track(rows))


@dataclass(frozen=True)
class YawSeries:
    """Columns of a yaw CSV: ``frame`` (N,), ``t`` (N,) s, ``yaw_deg`` (N,), ``confidence`` (N,) or ``None``."""

    frame: NDArray[np.int64]
    t: NDArray[np.float64]
    yaw_deg: NDArray[np.float64]
    confidence: NDArray[np.float64] | None


def read_yaw_csv(path: str | Path, what: str = "yaw file") -> YawSeries:
    """Read a track or ground-truth CSV; :class:`DatasetError` with the line number on any problem."""
    fields, rows = read_csv_rows(Path(path), what, COLUMNS[:3], "the header must start frame,t,yaw_deg")
    has_conf = "confidence" in fields
    frames: list[int] = []
    times: list[float] = []
    yaws: list[float] = []
    confs: list[float] = []
    for line, row in rows:
        try:
            frame, t, yaw = int(row["frame"]), float(row["t"]), float(row["yaw_deg"])
            conf = float(row["confidence"]) if has_conf and row["confidence"] not in ("", None) else math.nan
        except (TypeError, ValueError):
            raise DatasetError(f"{what} {path} line {line}: frame, t and yaw_deg must be numbers") from None
        if not (math.isfinite(t) and math.isfinite(yaw)):
            raise DatasetError(f"{what} {path} line {line}: t and yaw_deg must be finite")
        if times and t <= times[-1]:
            raise DatasetError(
                f"{what} {path} line {line}: t={t} does not increase (previous {times[-1]}); sort the file by time"
            )
        frames.append(frame)
        times.append(t)
        yaws.append(yaw)
        confs.append(conf)
    return YawSeries(np.asarray(frames, np.int64), np.asarray(times), np.asarray(yaws), np.asarray(confs) if has_conf else None)
