"""Files ``bag run`` writes besides bags: the per-frame CSV and the TUM trajectory."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Protocol

from ..atomic import atomic_writer
from ..io.predictions import heading_cell
from .bags import BagFrame
from .heading_sources import HeadingReading
from .pose import PoseFields


class FrameSink(Protocol):
    """Where the per-frame results of a bag run go (written by :meth:`close`)."""

    def add(self, frame: BagFrame, reading: HeadingReading | None, pose: PoseFields | None, belief: Any = None) -> None: ...

    def close(self) -> None: ...


class CsvSink:
    """One CSV row per frame: the absolute or the relative columns (and the fused ones)."""

    def __init__(self, path: Path, relative: bool, fused: bool = False):
        self.relative, self.fused = relative, fused
        self.rows: list[str] = [
            "frame,t,yaw_deg,confidence,yaw_std_deg"
            if relative
            else "frame,t,heading_deg,confidence,matches,heading_std_deg,p_opponent_half,x,y"
            + (",fused_heading_deg,fused_std_deg,flip_probability" if fused else "")
        ]
        self.path = path

    def add(self, frame: BagFrame, reading: HeadingReading | None, pose: PoseFields | None, belief: Any = None) -> None:
        self._add(frame, reading)
        if self.fused:
            self.rows[-1] += (
                ",,,"
                if belief is None
                else f",{heading_cell(math.degrees(belief.heading))},{math.degrees(belief.std):.3f},{belief.flip_probability:.4f}"
            )

    def _add(self, frame: BagFrame, reading: HeadingReading | None) -> None:
        if reading is None or reading.angle is None:
            self.rows.append(
                f"{frame.index},{frame.t:.9f},,0.000," if self.relative else f"{frame.index},{frame.t:.9f},,0.000,0,,0.500,,"
            )
            return
        std = f"{math.degrees(reading.angle_std):.3f}" if math.isfinite(reading.angle_std) else ""  # a std, not an angle to wrap
        if self.relative:
            self.rows.append(f"{frame.index},{frame.t:.9f},{math.degrees(reading.angle):.4f},{reading.confidence:.3f},{std}")
            return
        x, y = (f"{reading.position[0]:.4f}", f"{reading.position[1]:.4f}") if reading.position else ("", "")
        self.rows.append(
            f"{frame.index},{frame.t:.9f},{heading_cell(math.degrees(reading.angle))},{reading.confidence:.3f},"
            f"{reading.matches},{std},{(0.5 if reading.p_opponent_half is None else reading.p_opponent_half):.3f},{x},{y}"
        )

    def close(self) -> None:
        with atomic_writer(self.path, "w", encoding="utf-8", newline="") as handle:
            handle.write("\n".join(self.rows) + "\n")


class TumSink:
    """TUM trajectory: ``timestamp tx ty tz qx qy qz qw`` per answered frame (for ``evo``)."""

    def __init__(self, path: Path, relative: bool):
        self.path, self.relative = path, relative
        self.rows: list[str] = []

    def add(self, frame: BagFrame, reading: HeadingReading | None, pose: PoseFields | None, belief: Any = None) -> None:
        if pose is not None:
            qx, qy, qz, qw = pose.quaternion
            self.rows.append(f"{pose.stamp_ns * 1e-9:.9f} {pose.x:.6f} {pose.y:.6f} 0.0 {qx:.9f} {qy:.9f} {qz:.9f} {qw:.9f}")

    def close(self) -> None:
        with atomic_writer(self.path, "w", encoding="utf-8", newline="") as handle:
            handle.write("".join(r + "\n" for r in self.rows))
