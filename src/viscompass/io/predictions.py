"""The predictions CSV (``docs/conventions.md``): ``file,heading_deg,confidence,matches``.

One row per input image; ``heading_deg`` in ``[0, 360)`` (empty when there is no answer),
``confidence`` in ``[0, 1]``. When a pose was solved for any row (a multi-position map),
``x,y,pos_sigma`` follow (metres, field frame; empty where none was solved). With ``details``
three more columns follow: ``heading_std_deg``, ``p_opponent_half`` and ``estimator``.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from ..atomic import atomic_writer

COLUMNS = ("file", "heading_deg", "confidence", "matches")
DETAIL_COLUMNS = ("heading_std_deg", "p_opponent_half", "estimator")
POSE_COLUMNS = ("x", "y", "pos_sigma")


@dataclass(frozen=True)
class PredictionRow:
    file: str
    heading_deg: float | None
    confidence: float
    matches: int
    heading_std_deg: float | None = None
    p_opponent_half: float | None = None
    estimator: str = ""
    x: float | None = None
    y: float | None = None
    position_sigma: float | None = None  # the CSV column pos_sigma

    @staticmethod
    def failed(file: str) -> PredictionRow:
        return PredictionRow(file, None, 0.0, 0)


def _cell(value: float | None, digits: int) -> str:
    if value is None or not math.isfinite(value):
        return ""
    return f"{value:.{digits}f}"


def heading_cell(value: float | None, digits: int = 4) -> str:
    """A heading in ``[0, 360)`` degrees as text; rounding never gives 360."""
    if value is None or not math.isfinite(value):
        return ""
    return f"{round(value, digits) % 360.0:.{digits}f}"


def write_rows(handle: IO[str], rows: list[PredictionRow], details: bool = False) -> None:
    """The CSV; ``x,y,pos_sigma`` (metres) follow when any row has a solved position."""
    pose = any(r.x is not None for r in rows)
    writer = csv.writer(handle, lineterminator="\n")
    writer.writerow(COLUMNS + (POSE_COLUMNS if pose else ()) + (DETAIL_COLUMNS if details else ()))
    for r in rows:
        line = [r.file, heading_cell(r.heading_deg), f"{r.confidence:.4f}", str(r.matches)]
        if pose:
            line += [_cell(r.x, 3), _cell(r.y, 3), _cell(r.position_sigma, 3)]
        if details:
            line += [_cell(r.heading_std_deg, 4), _cell(r.p_opponent_half, 4), r.estimator]
        writer.writerow(line)


def format_rows(rows: list[PredictionRow], details: bool = False) -> str:
    buffer = io.StringIO()
    write_rows(buffer, rows, details)
    return buffer.getvalue()


def save_rows(path: str | Path, rows: list[PredictionRow], details: bool = False) -> None:
    """Write the predictions CSV atomically."""
    with atomic_writer(path, "w", newline="", encoding="utf-8") as handle:
        write_rows(handle, rows, details)


def read_rows(path: str | Path) -> list[PredictionRow]:
    """Read a predictions CSV (the four fixed columns; details when present)."""
    with open(path, newline="", encoding="utf-8") as handle:
        rows = []
        for rec in csv.DictReader(handle):
            h = rec.get("heading_deg", "")
            rows.append(
                PredictionRow(
                    file=rec["file"],
                    heading_deg=float(h) if h else None,
                    confidence=float(rec["confidence"]),
                    matches=int(rec["matches"]),
                    heading_std_deg=float(rec["heading_std_deg"]) if rec.get("heading_std_deg") else None,
                    p_opponent_half=float(rec["p_opponent_half"]) if rec.get("p_opponent_half") else None,
                    estimator=rec.get("estimator", "") or "",
                    x=float(rec["x"]) if rec.get("x") else None,
                    y=float(rec["y"]) if rec.get("y") else None,
                    position_sigma=float(rec["pos_sigma"]) if rec.get("pos_sigma") else None,
                )
            )
        return rows
