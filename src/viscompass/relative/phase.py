"""Baseline ``phase``: rotation by log-polar Fourier phase correlation (Reddy & Chatterji 1996).

The magnitude of an image's Fourier transform does not change when the image translates and
rotates with it; in log-polar coordinates that rotation is a shift along the angle axis, found by
phase correlation (``cv2.phaseCorrelate``). A real image's spectrum is point-symmetric, so the
rotation is known modulo 180 degrees: the candidate nearer the motion prior is taken. The centred
square of the frame is windowed (Hann) against border effects and the log-magnitude spectrum is
high-pass weighted, which sharpens the peak.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from ..geometry import wrap_pi
from .increments import precision_score
from .method import Increment
from .similarity import Similarity


@dataclass(frozen=True)
class PhaseSettings:
    size: int = 384  # the centred square is resampled to size x size before the FFT
    angles: int = 1440  # rows of the log-polar image: 0.25 degree each, refined to subpixel
    min_response: float = 0.05


@dataclass
class PhaseKeyframe:
    log_polar: NDArray[np.float32]
    features: int = 0


class PhaseMethod:
    name = "phase"

    def __init__(self, settings: PhaseSettings = PhaseSettings()) -> None:
        self.settings = settings
        n = settings.size
        self._window = cv2.createHanningWindow((n, n), cv2.CV_32F)
        fy = np.fft.fftshift(np.fft.fftfreq(n))
        radius = np.hypot(fy[:, None], fy[None, :])
        self._highpass = (radius / radius.max()).astype(np.float32)

    def _log_polar(self, gray: NDArray[np.uint8]) -> NDArray[np.float32] | None:
        h, w = gray.shape[:2]
        side = min(h, w)
        y0, x0 = (h - side) // 2, (w - side) // 2
        square = cv2.resize(gray[y0 : y0 + side, x0 : x0 + side], (self.settings.size,) * 2, interpolation=cv2.INTER_AREA)
        square = square.astype(np.float32)
        if float(square.std()) < 1.0:
            return None  # a flat frame has no spectrum to correlate
        spectrum = np.abs(np.fft.fftshift(np.fft.fft2((square - square.mean()) * self._window)))
        magnitude = (np.log1p(spectrum) * self._highpass).astype(np.float32)
        n = self.settings.size
        return cv2.warpPolar(
            magnitude, (n // 2, self.settings.angles), (n / 2.0, n / 2.0), n / 2.0, cv2.INTER_LINEAR | cv2.WARP_POLAR_LOG
        )

    def keyframe(self, gray: NDArray[np.uint8]) -> PhaseKeyframe | None:
        lp = self._log_polar(gray)
        return None if lp is None else PhaseKeyframe(lp)

    def estimate(self, key: PhaseKeyframe, gray: NDArray[np.uint8], prior: Similarity) -> Increment | None:
        lp = self._log_polar(gray)
        if lp is None:
            return None
        (_, dy), response = cv2.phaseCorrelate(key.log_polar, lp)
        if response < self.settings.min_response:
            return None
        base = 2.0 * math.pi * dy / self.settings.angles
        yaw = min((base, base + math.pi, base - math.pi), key=lambda a: abs(float(wrap_pi(a - prior.yaw))))
        yaw = prior.yaw + float(wrap_pi(yaw - prior.yaw))
        std = math.radians(0.5 * 360.0 / self.settings.angles) / max(response, 1e-3) ** 0.5
        conf = min(1.0, response / 0.3) * precision_score(std)
        # no features to count: the keyframe rule's count tests do not apply (tracked=None)
        return Increment(yaw, std, conf, Similarity(yaw, prior.scale, prior.tx, prior.ty), None, 1.0)
