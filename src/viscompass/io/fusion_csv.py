"""CSV layouts of ``viscompass fuse`` (degrees, as ``docs/conventions.md`` asks; t in seconds).

* absolute fixes: ``t,heading_deg,confidence`` (+ optional ``heading_std_deg``; ``live`` writes
  this; rows with an empty heading are skipped),
* relative yaw: ``t,yaw_deg`` (+ optional ``confidence``): ``track`` output, or odometry yaw
  (wrapped yaw is unwrapped: a step between rows is taken as the shorter way round),
* gyro: ``t,wz_deg_s`` or ``t,wz_rad_s`` (z rate, counter-clockwise),
* output: ``t,heading_deg,heading_std_deg,flip_probability,yaw_variance_rad2,gyro_bias_deg_s``.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from ..atomic import atomic_writer
from ..errors import DatasetError
from ..fusion.heading_filter import HeadingBelief
from ..fusion.streams import Fix, RateSample, YawSample
from .csv_rows import read_csv_rows

FUSED_COLUMNS = ("t", "heading_deg", "heading_std_deg", "flip_probability", "yaw_variance_rad2", "gyro_bias_deg_s")


def _rows(path: Path, what: str, required: tuple[str, ...]) -> tuple[list[str], list[tuple[int, dict[str, str]]]]:
    return read_csv_rows(path, f"{what} file", required, "see 'Fusion CSVs' in docs/formats.md for the layout")


def _number(row: dict[str, str], key: str, path: Path, line: int, what: str) -> float:
    try:
        value = float(row[key])
    except (TypeError, ValueError):
        raise DatasetError(f"{what} file {path} line {line}: {key} must be a number") from None
    if not math.isfinite(value):
        raise DatasetError(f"{what} file {path} line {line}: {key} must be finite")
    return value


def _check_time(t: float, previous: float | None, path: Path, line: int, what: str) -> None:
    if previous is not None and t < previous:
        raise DatasetError(f"{what} file {path} line {line}: t={t} is earlier than the previous row; sort the file by time")


def read_fixes(path: str | Path) -> list[Fix]:
    path = Path(path)
    fields, rows = _rows(path, "absolute", ("t", "heading_deg", "confidence"))
    fixes: list[Fix] = []
    previous = None
    for line, row in rows:
        t = _number(row, "t", path, line, "absolute")
        _check_time(t, previous, path, line, "absolute")
        previous = t
        if not (row.get("heading_deg") or "").strip():
            continue  # no answer for that image
        heading = math.radians(_number(row, "heading_deg", path, line, "absolute"))
        confidence = _number(row, "confidence", path, line, "absolute")
        if not 0.0 <= confidence <= 1.0:
            raise DatasetError(f"absolute file {path} line {line}: confidence {confidence} is not in [0, 1]")
        std = None
        if "heading_std_deg" in fields and (row.get("heading_std_deg") or "").strip():
            std = math.radians(_number(row, "heading_std_deg", path, line, "absolute"))
        fixes.append(Fix(t, heading, confidence, std))
    return fixes


def read_relative(path: str | Path) -> list[YawSample]:
    path = Path(path)
    fields, rows = _rows(path, "relative", ("t", "yaw_deg"))
    samples: list[YawSample] = []
    previous: float | None = None  # the last yaw read (rad, unwrapped)
    for line, row in rows:
        t = _number(row, "t", path, line, "relative")
        _check_time(t, samples[-1].t if samples else None, path, line, "relative")
        if not (row.get("yaw_deg") or "").strip():  # no answer for that frame (bag run --relative): a gap
            samples.append(YawSample(t, math.nan, 0.0))
            continue
        has_conf = "confidence" in fields and (row.get("confidence") or "").strip()
        conf = _number(row, "confidence", path, line, "relative") if has_conf else 1.0
        yaw = math.radians(_number(row, "yaw_deg", path, line, "relative"))
        if previous is not None:  # odometry yaw wraps at +-180: the shorter way round from the last one
            yaw = previous + math.remainder(yaw - previous, 2 * math.pi)
        previous = yaw
        samples.append(YawSample(t, yaw, conf))
    return samples


def read_gyro(path: str | Path) -> list[RateSample]:
    path = Path(path)
    fields, rows = _rows(path, "gyro", ("t",))
    if "wz_deg_s" in fields:
        key, scale = "wz_deg_s", math.pi / 180.0
    elif "wz_rad_s" in fields:
        key, scale = "wz_rad_s", 1.0
    else:
        raise DatasetError(f"gyro file {path} needs a column wz_deg_s or wz_rad_s (the z rate, counter-clockwise)")
    samples: list[RateSample] = []
    for line, row in rows:
        t = _number(row, "t", path, line, "gyro")
        _check_time(t, samples[-1].t if samples else None, path, line, "gyro")
        samples.append(RateSample(t, scale * _number(row, key, path, line, "gyro")))
    return samples


def save_fused(path: str | Path, beliefs: list[HeadingBelief]) -> None:
    with atomic_writer(path, "w", newline="") as handle:
        handle.write(format_fused(beliefs))


def format_fused(beliefs: list[HeadingBelief]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(FUSED_COLUMNS)
    for b in beliefs:
        writer.writerow(
            [
                f"{b.t:.6f}",
                f"{math.degrees(b.heading):.4f}",
                f"{math.degrees(b.std):.4f}",
                f"{b.flip_probability:.4f}",
                f"{b.yaw_variance:.6g}",
                f"{math.degrees(b.bias):.5f}",
            ]
        )
    return out.getvalue()
