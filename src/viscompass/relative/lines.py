"""Line segments from EDLines (Akinlar & Topal 2011) via OpenCV contrib ``ximgproc.EdgeDrawing``.

Liu et al. 2022 (section 3.3) pick EDLines because it is real time and parameter-light. The
defaults here trade a few short segments for speed: a gradient threshold of 36 and anchor
threshold of 8 (EdgeDrawing's defaults 20 and 0 find every faint edge of an aerial image and
cost 3-4x the time), Gaussian sigma 1.5 against sensor noise, and segments shorter than 6% of
the image width dropped, because the angle of a short segment is imprecise (its error grows as
1 / length).

EdgeDrawing places its edge pixels on the integer grid, so the least-squares fit of a segment
to them is pulled towards the image axes (the staircase of a digital line): measured here, a
photograph turned by 10 degrees gave segments at 9.6-10.0 degrees. :func:`refine_segments` moves
each segment onto the sub-pixel edge -- the peak of the intensity derivative across the line,
refined by a parabola, at a dozen places along it -- and refits the line by total least squares.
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
    min_length: float = 0.06
    max_lines: int = 60
    refine_positions: int = 12
    refine_half_width: float = 3.0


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

    def detect(self, gray: NDArray[np.uint8], scale: float = 1.0, refine: bool = True) -> NDArray[np.float32]:
        """Segments of ``gray``; ``scale`` < 1 detects on a resized copy (faster), ``refine`` moves them sub-pixel."""
        small = gray if scale == 1.0 else cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        detector = self._configure(small.shape[1])
        detector.detectEdges(small)
        lines = detector.detectLines()
        if lines is None or len(lines) == 0:
            return np.empty((0, 4), np.float32)
        segments = np.asarray(lines, dtype=np.float32).reshape(-1, 4)
        if scale != 1.0:  # pixel centres: x_full = (x_small + 0.5) / scale - 0.5
            segments = (segments + 0.5) / scale - 0.5
        lengths = np.hypot(segments[:, 2] - segments[:, 0], segments[:, 3] - segments[:, 1])
        segments = segments[np.argsort(-lengths)[: self.settings.max_lines]]
        if not refine:
            return segments
        return refine_segments(gray, segments, self.settings.refine_positions, self.settings.refine_half_width)


def refine_segments(
    gray: NDArray[np.uint8], segments: NDArray, positions: int = 12, half_width: float = 3.0
) -> NDArray[np.float32]:
    """Segments moved onto the sub-pixel intensity edge and refitted (see the module docstring).

    Parameters
    ----------
    segments : (N, 4) ``x1, y1, x2, y2``. positions : places sampled along each segment;
    half_width : how far across the line (pixels) the edge is searched.

    A segment keeps its original geometry when fewer than a third of the places show a clear,
    consistent edge peak.
    """
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    if seg.shape[0] == 0:
        return seg.astype(np.float32)
    p0, p1 = seg[:, 0:2], seg[:, 2:4]
    d = p1 - p0
    length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
    u = d / length[:, None]
    normal = np.stack([-u[:, 1], u[:, 0]], axis=1)
    t = np.linspace(0.1, 0.9, positions)
    step = 0.5
    offsets = np.arange(-half_width - step, half_width + step + 1e-9, step)  # intensities; derivatives between them
    base = p0[:, None, :] + t[None, :, None] * d[:, None, :]  # (N, P, 2)
    grid = base[:, :, None, :] + offsets[None, None, :, None] * normal[:, None, None, :]
    flat = grid.reshape(-1, 2).astype(np.float32)
    values = cv2.remap(
        gray, flat[:, 0].reshape(1, -1), flat[:, 1].reshape(1, -1), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
    )
    profile = values.reshape(seg.shape[0], positions, offsets.size).astype(np.float64)
    deriv = np.abs(np.diff(profile, axis=2))  # at offsets[:-1] + step / 2
    centres = offsets[:-1] + step / 2
    k = np.argmax(deriv, axis=2)
    interior = (k > 0) & (k < deriv.shape[2] - 1)
    kc = np.clip(k, 1, deriv.shape[2] - 2)
    left = np.take_along_axis(deriv, (kc - 1)[..., None], axis=2)[..., 0]
    mid = np.take_along_axis(deriv, kc[..., None], axis=2)[..., 0]
    right = np.take_along_axis(deriv, (kc + 1)[..., None], axis=2)[..., 0]
    curvature = left - 2 * mid + right
    shift = np.where(curvature < -1e-9, 0.5 * (left - right) / np.where(curvature < -1e-9, curvature, -1.0), 0.0)
    offset = centres[kc] + np.clip(shift, -0.5, 0.5) * step
    strength = mid
    good = interior & (strength >= 4.0)
    # one edge per segment: places whose peak is off the segment's median offset by more than a
    # pixel found a neighbouring edge (texture, a shadow) and are dropped; a segment without a
    # single clear peak (a flat patch of a real frame) has no median and keeps its geometry below
    median = np.zeros(seg.shape[0])
    edged = good.any(axis=1)
    median[edged] = row_nanmedian(np.where(good[edged], offset[edged], np.nan))
    good &= np.abs(offset - median[:, None]) <= 1.0
    pts = base + offset[..., None] * normal[:, None, :]  # (N, P, 2) edge points
    w = np.where(good, strength, 0.0)
    wsum = np.maximum(w.sum(axis=1), 1e-12)
    centre = (w[..., None] * pts).sum(axis=1) / wsum[:, None]
    r = pts - centre[:, None, :]
    sxx, syy, sxy = ((w * r[..., 0] ** 2).sum(axis=1), (w * r[..., 1] ** 2).sum(axis=1), (w * r[..., 0] * r[..., 1]).sum(axis=1))
    theta = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)  # principal axis of the weighted scatter
    direction = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    direction *= np.where((direction * u).sum(axis=1) < 0, -1.0, 1.0)[:, None]
    new0 = centre + ((p0 - centre) * direction).sum(axis=1)[:, None] * direction
    new1 = centre + ((p1 - centre) * direction).sum(axis=1)[:, None] * direction
    refit = good.sum(axis=1) >= max(3, positions // 3)
    refined = np.where(refit[:, None], np.concatenate([new0, new1], axis=1), seg)
    return refined.astype(np.float32)


def row_nanmedian(values: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.nanmedian(values, axis=1)`` for rows with at least one number, by one sort (NaN sort
    last): numpy's masked-array path for small arrays cost a seventh of ``pl``'s time per frame.

    >>> row_nanmedian(np.array([[3.0, np.nan, 1.0], [2.0, 4.0, np.nan]])).tolist()
    [2.0, 3.0]
    """
    ordered = np.sort(values, axis=1)
    count = (~np.isnan(values)).sum(axis=1)
    rows = np.arange(values.shape[0])
    return 0.5 * (ordered[rows, (count - 1) // 2] + ordered[rows, count // 2])
