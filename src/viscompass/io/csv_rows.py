"""Reading a small CSV with required columns, for the yaw and fusion layouts."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..errors import DatasetError


def read_csv_rows(
    path: Path, what: str, required: tuple[str, ...], hint: str
) -> tuple[list[str], list[tuple[int, dict[str, str]]]]:
    """The header and ``(line number, row)`` pairs; :class:`DatasetError` for a missing or unreadable
    file, missing columns (``hint`` says the layout) or no rows."""
    if not path.is_file():
        raise DatasetError(f"{what} {path} does not exist; give a CSV with columns {','.join(required)}")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"cannot read {what} {path}: {exc}; give a UTF-8 CSV file") from exc
    reader = csv.DictReader(io.StringIO(text))
    fields = list(reader.fieldnames or [])
    missing = [c for c in required if c not in fields]
    if missing:
        raise DatasetError(f"{what} {path} lacks the column(s) {', '.join(missing)}; {hint}")
    rows = list(enumerate(reader, start=2))
    if not rows:
        raise DatasetError(f"{what} {path} has no rows")
    return fields, rows
