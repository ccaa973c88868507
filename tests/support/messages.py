"""ROS-message-like objects (``SimpleNamespace``) for driving the node without a transport."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from viscompass.ros.rosmsg import image_fields


def image_message_of(
    image: np.ndarray, stamp: tuple[int, int] = (5, 0), frame_id: str = "camera_optical_frame", **changes
) -> SimpleNamespace:
    """A ``sensor_msgs/Image``-like message of ``image`` stamped ``(sec, nanosec)``."""
    f = image_fields(image)
    fields = dict(height=f.height, width=f.width, encoding=f.encoding, is_bigendian=0, step=f.step, data=f.data.tobytes())
    fields.update(changes)
    header = SimpleNamespace(stamp=SimpleNamespace(sec=stamp[0], nanosec=stamp[1]), frame_id=frame_id)
    return SimpleNamespace(header=header, **fields)


def prior_msg(x: float, y: float, variance: float, stamp: tuple[int, int] = (5, 0)) -> SimpleNamespace:
    """A ``PoseWithCovarianceStamped``-like position estimate with x/y variance ``variance``."""
    covariance = [0.0] * 36
    covariance[0] = covariance[7] = variance
    position = SimpleNamespace(x=x, y=y, z=0.0)
    return SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(sec=stamp[0], nanosec=stamp[1])),
        pose=SimpleNamespace(pose=SimpleNamespace(position=position), covariance=covariance),
    )
