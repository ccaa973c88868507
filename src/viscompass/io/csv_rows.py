"""Reading a small CSV with required columns, shared by the dataset, yaw and fusion layouts.

Only a regular file of at most :data:`MAX_CSV_BYTES` is read; a field over the csv module's
limit (131072 characters) or another CSV error is a :class:`DatasetError` with its line number.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..errors import DatasetError
from ..inputs import read_regular_file

#: The largest CSV read (an index of a million images is about 50 MB).
MAX_CSV_BYTES = 1 << 30


def read_csv_text(path: Path, what: str, hint: str) -> str:
    """The text of a UTF-8 CSV (a BOM dropped); :class:`DatasetError` for a missing or unreadable
    path, anything but a regular file, a file over :data:`MAX_CSV_BYTES` or bytes that are not UTF-8."""
    data = read_regular_file(path, what, DatasetError, max_bytes=MAX_CSV_BYTES)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise DatasetError(f"cannot read {what} {path}: line {line} is not UTF-8 text; {hint}") from None


def parse_csv(text: str, path: Path, what: str, strip_header: bool = False) -> tuple[list[str], list[tuple[int, dict[str, str]]]]:
    """The header (names stripped of spaces when ``strip_header``) and ``(line number, row)`` pairs
    of CSV ``text``; :class:`DatasetError` naming the line for a CSV error (a field too long)."""
    reader = csv.DictReader(io.StringIO(text, newline=""))
    rows: list[tuple[int, dict[str, str]]] = []
    try:
        fields = list(reader.fieldnames or [])
        if strip_header:
            fields = [f.strip() for f in fields]
            reader.fieldnames = fields
        for number, row in enumerate(reader, start=2):
            rows.append((number, row))
    except csv.Error as exc:
        raise DatasetError(f"{what} {path} line {reader.reader.line_num}: {exc}; check the file") from None
    return fields, rows


def read_csv_rows(
    path: Path, what: str, required: tuple[str, ...], hint: str
) -> tuple[list[str], list[tuple[int, dict[str, str]]]]:
    """The header and ``(line number, row)`` pairs; :class:`DatasetError` for a missing or unreadable
    file, missing columns (``hint`` says the layout), a CSV error (with its line) or no rows."""
    if not path.exists() and not path.is_symlink():
        raise DatasetError(f"{what} {path} does not exist; give a CSV with columns {','.join(required)}")
    text = read_csv_text(path, what, hint)
    fields, rows = parse_csv(text, path, what)
    missing = [c for c in required if c not in fields]
    if missing:
        raise DatasetError(f"{what} {path} lacks the column(s) {', '.join(missing)}; {hint}")
    if not rows:
        raise DatasetError(f"{what} {path} has no rows")
    return fields, rows
