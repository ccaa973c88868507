"""A heading reading as the fields of ``geometry_msgs/PoseWithCovarianceStamped`` (no transport).

Orientation is the yaw about +z (REP 103, radians). The 6x6 covariance is row-major over
``(x, y, z, roll, pitch, yaw)``. Variables the compass does not measure (x, y without a solved
pose; z, roll, pitch always) get :data:`UNKNOWN_VARIANCE` on the diagonal and zero
correlation, so a filter that fuses them anyway gives them no weight (REP 145: report what is
known, mark the rest as unknown rather than as exact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..fusion.heading_filter import HeadingBelief
from ..geometry import wrap_2pi
from .heading_sources import HeadingReading
from .rosmsg import quaternion_from_yaw, yaw_from_quaternion

#: Variance (m^2 or rad^2) of a variable that is not measured.
UNKNOWN_VARIANCE = 1.0e6
X, Y, Z, ROLL, PITCH, YAW = range(6)


@dataclass(frozen=True)
class PoseFields:
    """What goes into the pose message: header, position, orientation, covariance."""

    stamp_ns: int
    frame_id: str
    x: float
    y: float
    quaternion: tuple[float, float, float, float]  # x, y, z, w
    covariance: tuple[float, ...]  # 36, row-major

    @property
    def yaw(self) -> float:
        return yaw_from_quaternion(*self.quaternion)


def pose_covariance(yaw_std: float, position_cov: np.ndarray | None = None) -> tuple[float, ...]:
    """The 36 covariance entries: yaw variance, x/y from ``position_cov`` or unknown, the rest unknown."""
    cov = np.zeros((6, 6))
    for i in (X, Y, Z, ROLL, PITCH):
        cov[i, i] = UNKNOWN_VARIANCE
    cov[YAW, YAW] = min(float(yaw_std) ** 2, UNKNOWN_VARIANCE) if math.isfinite(yaw_std) else UNKNOWN_VARIANCE
    if position_cov is not None:
        cov[:2, :2] = np.asarray(position_cov, dtype=np.float64)[:2, :2]
    return tuple(cov.ravel().tolist())  # Python floats


def flipped(reading: HeadingReading) -> HeadingReading:
    """The reading in the frame of the second half (field rotated by 180 degrees).

    Heading (and the matches' votes) + pi, position negated, field side swapped; covariances are unchanged by a
    rotation of 180 degrees. A relative reading is returned as it is (it has no field frame).
    """
    if reading.relative or reading.angle is None:
        return reading
    position = None if reading.position is None else (-reading.position[0], -reading.position[1])
    p_side = None if reading.p_opponent_half is None else 1.0 - reading.p_opponent_half
    votes = None if reading.votes is None else reading.votes + math.pi
    angle = float(wrap_2pi(reading.angle + math.pi))
    return replace(reading, angle=angle, position=position, p_opponent_half=p_side, votes=votes)


def pose_fields(reading: HeadingReading, stamp_ns: int, frame_id: str) -> PoseFields | None:
    """The pose message fields of a reading; ``None`` when it has no answer."""
    if reading.angle is None:
        return None
    x, y = reading.position if reading.position is not None else (0.0, 0.0)
    return PoseFields(
        stamp_ns=int(stamp_ns),
        frame_id=frame_id,
        x=float(x),
        y=float(y),
        quaternion=quaternion_from_yaw(reading.angle),
        covariance=pose_covariance(reading.angle_std, reading.position_cov),
    )


def fused_pose_fields(belief: HeadingBelief, stamp_ns: int, frame_id: str) -> PoseFields:
    """The pose fields of a :class:`viscompass.fusion.HeadingBelief`: its heading, and as yaw
    variance the belief's whole second moment (``std^2 + flip_probability * pi^2``)."""
    return PoseFields(
        stamp_ns=int(stamp_ns),
        frame_id=frame_id,
        x=0.0,
        y=0.0,
        quaternion=quaternion_from_yaw(belief.heading),
        covariance=pose_covariance(math.sqrt(belief.yaw_variance)),
    )
