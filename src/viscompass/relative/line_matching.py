"""LK-ZNCC line matching without descriptors (Liu et al. 2022, section 3.3).

Each keyframe segment carries a few sample points; they are tracked into the current frame by
optical flow (:mod:`.flow`), which predicts where the segment went. A detected segment of the
current frame is its match when it passes geometric checks against that prediction -- the angle,
the distance of the tracked samples from its line, the overlap of the samples with its extent
(the midpoint check) and the length -- and a photometric check: the zero-mean normalised
cross-correlation (ZNCC, Di Stefano & Mattoccia 2003) of intensity strips sampled along and across
both segments, each in its own frame, which makes it invariant to rotation and to affine changes of
brightness (cloud shadows, exposure).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from .angles import included_angle, segment_vectors
from .lines import refine_segments

SAMPLE_PARAMS = np.array([0.1, 0.3, 0.5, 0.7, 0.9])  # where along a segment the flow samples sit
MIDDLE_SAMPLE = 2


@dataclass(frozen=True)
class LineMatchSettings:
    """Thresholds of the geometric and photometric checks (pixels at 640 px width, scaled)."""

    max_angle_deg: float = 4.0
    max_distance: float = 2.0
    min_overlap: float = 0.6
    length_ratio: tuple[float, float] = (0.5, 2.0)
    min_zncc: float = 0.6
    strip_along: int = 9
    strip_across: int = 3  # samples each side of the line, 1 px apart


@dataclass(frozen=True)
class LinePairs:
    """Matched segments. ``keyframe`` and ``current`` are (M, 4), ``current`` oriented like ``keyframe``;
    ``keyframe_mid`` / ``current_mid`` (M, 2) are corresponding points on them; ``zncc`` (M,).
    Both segments span the same physical part of the edge."""

    keyframe: NDArray[np.float64]
    current: NDArray[np.float64]
    keyframe_mid: NDArray[np.float64]
    current_mid: NDArray[np.float64]
    zncc: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.keyframe.shape[0])

    def yaw_increments(self) -> NDArray[np.float64]:
        """The included angle of each pair's line vectors (section 3.4, eq. 12-13)."""
        return included_angle(segment_vectors(self.keyframe), segment_vectors(self.current))

    def weights(self) -> NDArray[np.float64]:
        """Squared overlap lengths: a segment's angle error shrinks as 1 / length."""
        lk = np.hypot(*segment_vectors(self.keyframe).T)
        lc = np.hypot(*segment_vectors(self.current).T)
        return np.minimum(lk, lc) ** 2

    @staticmethod
    def empty() -> LinePairs:
        z2, z4 = np.empty((0, 2)), np.empty((0, 4))
        return LinePairs(z4, z4, z2, z2, np.empty(0))


def sample_points(segments: NDArray) -> NDArray[np.float64]:
    """(N, S, 2) flow sample points along (N, 4) segments, at :data:`SAMPLE_PARAMS`."""
    s = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    p0, p1 = s[:, None, 0:2], s[:, None, 2:4]
    return p0 + SAMPLE_PARAMS[None, :, None] * (p1 - p0)


def strips(gray: NDArray[np.uint8], start: NDArray, end: NDArray, along: int, across: int) -> NDArray[np.float32]:
    """(N, along * (2 * across + 1)) intensities sampled on a grid along ``start -> end`` and across it."""
    d = end - start
    length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
    u = d / length[:, None]
    normal = np.stack([-u[:, 1], u[:, 0]], axis=1)
    t = np.linspace(0.0, 1.0, along)
    o = np.arange(-across, across + 1, dtype=np.float64)
    grid = (
        start[:, None, None, :] + t[None, :, None, None] * d[:, None, None, :] + o[None, None, :, None] * normal[:, None, None, :]
    )
    grid = grid.reshape(start.shape[0], -1, 2).astype(np.float32)
    values = cv2.remap(gray, grid[..., 0], grid[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    return values.astype(np.float32)


def zncc_rows(a: NDArray, b: NDArray) -> NDArray[np.float64]:
    """Zero-mean normalised cross-correlation of corresponding rows, in [-1, 1] (0 for a flat row)."""
    a = a - a.mean(axis=1, keepdims=True)
    b = b - b.mean(axis=1, keepdims=True)
    denom = np.sqrt((a * a).sum(axis=1) * (b * b).sum(axis=1))
    return np.where(denom > 1e-6, (a * b).sum(axis=1) / np.maximum(denom, 1e-6), 0.0)


def match_lines(
    keyframe_gray: NDArray[np.uint8],
    keyframe_segments: NDArray,
    tracked_samples: NDArray,
    tracked_ok: NDArray[np.bool_],
    current_gray: NDArray[np.uint8],
    current_segments: NDArray,
    settings: LineMatchSettings = LineMatchSettings(),
) -> LinePairs:
    """Pair keyframe segments with current segments (see the module docstring).

    Parameters
    ----------
    keyframe_segments : (M, 4); tracked_samples : (M, S, 2) their flow samples in the current frame,
        tracked_ok : (M, S); current_segments : (N, 4) detected in the current frame.
    """
    kseg = np.asarray(keyframe_segments, dtype=np.float64).reshape(-1, 4)
    cseg = np.asarray(current_segments, dtype=np.float64).reshape(-1, 4)
    if kseg.shape[0] == 0 or cseg.shape[0] == 0:
        return LinePairs.empty()
    scale = current_gray.shape[1] / 640.0
    samples = np.asarray(tracked_samples, dtype=np.float64)
    ok = np.asarray(tracked_ok, dtype=bool)
    usable = (ok.sum(axis=1) >= 3) & ok[:, 0] & ok[:, -1]
    if not usable.any():
        return LinePairs.empty()
    # predicted direction of each keyframe segment in the current frame, from its end samples
    pred_dir = samples[:, -1] - samples[:, 0]
    pred_len = np.hypot(pred_dir[:, 0], pred_dir[:, 1]) / (SAMPLE_PARAMS[-1] - SAMPLE_PARAMS[0])
    cvec = cseg[:, 2:4] - cseg[:, 0:2]
    clen = np.hypot(cvec[:, 0], cvec[:, 1])
    cu = cvec / np.maximum(clen, 1e-9)[:, None]
    # angle between predicted and detected directions, modulo 180 degrees: (M, N)
    pu = pred_dir / np.maximum(np.hypot(pred_dir[:, 0], pred_dir[:, 1]), 1e-9)[:, None]
    cos = pu @ cu.T
    angle_ok = np.abs(cos) >= np.cos(np.radians(settings.max_angle_deg))
    # distances of the tracked samples from each current line, and where they project along it
    rel = samples[:, None, :, :] - cseg[None, :, None, 0:2]  # (M, N, S, 2)
    along = (rel * cu[None, :, None, :]).sum(axis=-1) / np.maximum(clen, 1e-9)[None, :, None]
    across = np.abs(rel[..., 0] * cu[None, :, None, 1] - rel[..., 1] * cu[None, :, None, 0])
    valid = ok[:, None, :]
    n_valid = np.maximum(valid.sum(axis=-1), 1)
    mean_dist = np.where(valid, across, 0.0).sum(axis=-1) / n_valid
    inside = (along >= -0.05) & (along <= 1.05) & valid
    overlap = inside.sum(axis=-1) / n_valid
    ratio = clen[None, :] / np.maximum(pred_len[:, None], 1e-9)
    geometric = (
        usable[:, None]
        & angle_ok
        & (mean_dist <= settings.max_distance * scale)
        & (overlap >= settings.min_overlap)
        & (ratio >= settings.length_ratio[0])
        & (ratio <= settings.length_ratio[1])
    )
    mi, ni = np.nonzero(geometric)
    if mi.size == 0:
        return LinePairs.empty()
    # the same physical span in both frames: the keyframe segment between its first and last flow
    # samples, and where those samples were tracked to (each pixel of an edge moves with the
    # ground, whereas where the detector breaks a curved edge into segments depends on the pixel
    # grid and would bias the angle towards the image axes)
    k0 = kseg[mi, 0:2] + SAMPLE_PARAMS[0] * (kseg[mi, 2:4] - kseg[mi, 0:2])
    k1 = kseg[mi, 0:2] + SAMPLE_PARAMS[-1] * (kseg[mi, 2:4] - kseg[mi, 0:2])
    s0, s1 = samples[mi, 0], samples[mi, -1]
    across_px = max(1, int(round(settings.strip_across * scale)))
    score = zncc_rows(
        strips(keyframe_gray, k0, k1, settings.strip_along, across_px),
        strips(current_gray, s0, s1, settings.strip_along, across_px),
    )
    # best candidate per keyframe segment, then keep each current segment once
    order = np.lexsort((-score, mi))
    best = order[np.r_[True, mi[order][1:] != mi[order][:-1]]]
    best = best[score[best] >= settings.min_zncc]
    best = best[np.argsort(-score[best])]
    _, first = np.unique(ni[best], return_index=True)
    best = best[np.sort(first)]
    if best.size == 0:
        return LinePairs.empty()
    kmid = sample_points(kseg[mi[best]])[:, MIDDLE_SAMPLE]
    cmid = samples[mi[best], MIDDLE_SAMPLE]
    # both spans moved onto their sub-pixel edges and refitted: the line vectors of the pair
    return LinePairs(
        keyframe=refine_segments(keyframe_gray, np.concatenate([k0[best], k1[best]], axis=1)).astype(np.float64),
        current=refine_segments(current_gray, np.concatenate([s0[best], s1[best]], axis=1)).astype(np.float64),
        keyframe_mid=kmid,
        current_mid=cmid,
        zncc=score[best],
    )
