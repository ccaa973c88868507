"""Coarse-to-fine optical flow from a keyframe to the current frame (Liu et al. 2022, 3.2 and 3.3).

*Coarse*: the current frame is warped back by the predicted motion (the previous frame's
similarity, extrapolated), so what remains between keyframe and warped frame is a small residual
-- pyramidal Lucas-Kanade (Lucas & Kanade 1981) assumes a translating patch and degrades beyond
~10 degrees of rotation, which a turning UAV reaches within a fraction of a second. *Fine*:
pyramidal LK from the top pyramid level down to full resolution, then the tracked points are
mapped back into current-frame pixels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from .similarity import Similarity


@dataclass(frozen=True)
class FlowSettings:
    """LK window (pixels at 640 px width, scaled), pyramid levels and the per-point error limit."""

    window: int = 17
    levels: int = 3
    max_error: float = 12.0
    iterations: int = 20
    match_gain: bool = True


@dataclass
class KeyframeImage:
    """A keyframe's grey image with the LK window and pyramid depth for its size.

    (OpenCV's Python binding does not take prebuilt pyramids in ``calcOpticalFlowPyrLK``, so the
    pyramid is rebuilt per call; it costs well under a millisecond at 640x480.)
    """

    gray: NDArray[np.uint8]
    window: tuple[int, int]
    levels: int
    mean: float = 0.0


def window_size(width: int, settings: FlowSettings) -> tuple[int, int]:
    side = max(7, int(round(settings.window * width / 640.0)) | 1)
    return side, side


def keyframe_image(gray: NDArray[np.uint8], settings: FlowSettings) -> KeyframeImage:
    return KeyframeImage(gray, window_size(gray.shape[1], settings), settings.levels, float(cv2.mean(gray)[0]))


def warp_to_keyframe(current: NDArray[np.uint8], prior: Similarity) -> NDArray[np.uint8]:
    """The current frame resampled into the keyframe's pixel grid under the predicted motion."""
    h, w = current.shape[:2]
    warped = cv2.warpAffine(
        current, prior.matrix(), (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE
    )
    return cast(NDArray[np.uint8], warped)


def track(
    key: KeyframeImage, current: NDArray[np.uint8], points: NDArray, prior: Similarity, settings: FlowSettings
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Track keyframe ``points`` (N, 2) into the current frame; returns current pixels and a success mask."""
    pts = np.asarray(points, dtype=np.float32).reshape(-1, 1, 2)
    if pts.shape[0] == 0:
        return np.empty((0, 2)), np.empty(0, dtype=bool)
    warped = warp_to_keyframe(current, prior)
    if settings.match_gain:  # LK assumes constant brightness; auto exposure and clouds change the gain
        gain = float(key.mean) / max(float(cv2.mean(warped)[0]), 1.0)
        if abs(gain - 1.0) > 0.01:
            warped = cast(NDArray[np.uint8], cv2.convertScaleAbs(warped, alpha=gain))
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, settings.iterations, 0.01)
    moved, status, error = cv2.calcOpticalFlowPyrLK(
        key.gray, warped, pts, None, winSize=key.window, maxLevel=key.levels, criteria=criteria
    )
    h, w = current.shape[:2]
    tracked = prior.apply(moved.reshape(-1, 2))
    ok = (status.ravel() == 1) & (error.ravel() < settings.max_error)
    ok &= (tracked[:, 0] >= 0) & (tracked[:, 0] <= w - 1) & (tracked[:, 1] >= 0) & (tracked[:, 1] <= h - 1)
    return tracked, ok
