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
from ..errors import DatasetError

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
    """Read a predictions CSV (the four fixed columns; details when present);
    :class:`DatasetError` naming the line for anything malformed."""
    rows = []
    line = 1
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            reader = csv.DictReader(handle)
            missing = [c for c in ("file", "confidence", "matches") if c not in (reader.fieldnames or [])]
            if missing:
                raise DatasetError(f"predictions file {path} lacks the column(s) {', '.join(missing)}")
            for rec in reader:
                line = reader.line_num
                rows.append(_row(rec))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DatasetError(
            f"cannot read predictions file {path} (line {line}: {str(exc)[:120]}); give a CSV 'predict' wrote"
        ) from None
    except (KeyError, TypeError, ValueError):
        raise DatasetError(f"predictions file {path} line {line}: a value is missing or not a number") from None
    return rows


def _row(rec: dict[str, str]) -> PredictionRow:
    def number(key: str) -> float | None:
        text = rec.get(key) or ""
        if not text:
            return None
        value = float(text)
        if not math.isfinite(value):
            raise ValueError(f"{key} is not finite")
        return value

    h = rec.get("heading_deg", "")
    confidence = number("confidence")
    if rec["file"] is None or confidence is None:
        raise ValueError("file and confidence are required")
    return PredictionRow(
        file=rec["file"],
        heading_deg=number("heading_deg") if h else None,
        confidence=confidence,
        matches=int(rec["matches"]),
        heading_std_deg=number("heading_std_deg"),
        p_opponent_half=number("p_opponent_half"),
        estimator=rec.get("estimator", "") or "",
        x=number("x"),
        y=number("y"),
        position_sigma=number("pos_sigma"),
    )
