"""Line segments from EDLines (Akinlar & Topal 2011) via OpenCV contrib ``ximgproc.EdgeDrawing``.

Liu et al. 2022 (section 3.3) pick EDLines because it is real time and parameter-light. The
defaults here trade a few short segments for speed: a gradient threshold of 36 and anchor
threshold of 8 (EdgeDrawing's defaults 20 and 0 find every faint edge of an aerial image and
cost 3-4x the time), Gaussian sigma 1.5 against sensor noise, and segments shorter than 4% of
the image width dropped, because the angle of a short segment is imprecise (its error grows as
1 / length).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class LineSettings:
    """EdgeDrawing parameters; ``min_length`` is a fraction of the image width."""

    gradient_threshold: int = 36
    anchor_threshold: int = 8
    sigma: float = 1.5
    min_length: float = 0.04
    max_lines: int = 60


class LineDetector:
    """Detects (N, 4) float32 segments ``x1, y1, x2, y2``, longest first."""

    def __init__(self, settings: LineSettings = LineSettings()) -> None:
        self.settings = settings
        self._width = -1
        self._detector: cv2.ximgproc.EdgeDrawing | None = None

    def _configure(self, width: int) -> cv2.ximgproc.EdgeDrawing:
        if self._detector is None or width != self._width:
            detector = cv2.ximgproc.createEdgeDrawing()
            params = cv2.ximgproc.EdgeDrawing.Params()
            params.GradientThresholdValue = self.settings.gradient_threshold
            params.AnchorThresholdValue = self.settings.anchor_threshold
            params.Sigma = self.settings.sigma
            params.MinLineLength = max(8, int(round(self.settings.min_length * width)))
            detector.setParams(params)
            self._detector, self._width = detector, width
        return self._detector

    def detect(self, gray: NDArray[np.uint8]) -> NDArray[np.float32]:
        detector = self._configure(gray.shape[1])
        detector.detectEdges(gray)
        lines = detector.detectLines()
        if lines is None or len(lines) == 0:
            return np.empty((0, 4), np.float32)
        segments = np.asarray(lines, dtype=np.float32).reshape(-1, 4)
        lengths = np.hypot(segments[:, 2] - segments[:, 0], segments[:, 3] - segments[:, 1])
        return segments[np.argsort(-lengths)[: self.settings.max_lines]]
