"""ORB level by level: the features of one ``cv2.ORB`` call, its pyramid levels spread over threads.

OpenCV's ORB (Rublee et al. 2011) treats every level of its image pyramid on its own: FAST
corners, the image-border cull, the Harris re-ranking down to the level's share of the budget,
the intensity-centroid angle and the rBRIEF descriptor of the smoothed level. Only the pyramid
chains the levels (each is resized from the one before). So this builds the pyramid as ORB does
(``INTER_LINEAR_EXACT`` from the previous level, the mask resized and kept where it stays 255)
and runs a one-level ORB with the level's budget on each level, the levels grouped by area over
:func:`viscompass.parallel.thread_count` threads. The result is bit-identical to the one call:
the same keypoints in the same order, the same descriptors, responses and sizes
(``tests/test_orb_levels.py`` compares them on real photographs, sizes, budgets and masks).
One call is single-threaded; two threads take ~0.6 of its time on a 640x480 image.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from .parallel import balanced_groups, run_all

#: ORB's defaults for what viscompass does not set (patch size 31, WTA_K 2, Harris score, level 0 first).
PATCH_SIZE = 31


#: Keypoints in full-image coordinates (N, 2), descriptors (N, 32), responses (N,) and sizes (N,):
#: the fields of :class:`viscompass.features.Features`, in that order.
LevelArrays = tuple[NDArray[np.float32], NDArray[np.uint8], NDArray[np.float32], NDArray[np.float32]]


def level_budgets(max_features: int, scale_factor: float, n_levels: int) -> list[int]:
    """ORB's share of ``max_features`` per level: a geometric series of ratio ``1/scale_factor``.

    As ``ORB_Impl::detectAndCompute`` computes it, in single precision; the last level takes
    what is left.
    """
    factor = np.float32(1.0) / np.float32(scale_factor)
    desired = np.float32(max_features) * (np.float32(1.0) - factor) / (np.float32(1.0) - np.float32(float(factor) ** n_levels))
    budgets = []
    for _ in range(n_levels - 1):
        budgets.append(int(np.rint(desired)))
        desired = np.float32(desired * factor)
    budgets.append(max(max_features - sum(budgets), 0))
    return budgets


def level_scales(scale_factor: float, n_levels: int) -> list[np.float32]:
    """Each level's scale, ``scale_factor ** level`` as ORB stores it (the factor is a float)."""
    factor = float(np.float32(scale_factor))
    return [np.float32(factor**level) for level in range(n_levels)]


class LevelwiseOrb:
    """``cv2.ORB`` with these parameters, run level by level (see the module's docstring)."""

    def __init__(self, max_features: int, scale_factor: float, n_levels: int, edge_threshold: int, fast_threshold: int):
        self.scales = level_scales(scale_factor, n_levels)
        self.budgets = level_budgets(max_features, scale_factor, n_levels)
        self._levels = [
            cv2.ORB.create(
                nfeatures=max(budget, 1),
                scaleFactor=scale_factor,
                nlevels=1,
                edgeThreshold=edge_threshold,
                firstLevel=0,
                WTA_K=2,
                scoreType=cv2.ORB_HARRIS_SCORE,
                patchSize=PATCH_SIZE,
                fastThreshold=fast_threshold,
            )
            for budget in self.budgets
        ]

    def detect(self, gray: NDArray[np.uint8], mask: NDArray[np.uint8] | None, threads: int) -> LevelArrays:
        """The features of ``gray`` (8-bit, one channel), on up to ``threads`` threads.

        Raises ``cv2.error`` where the one call would (a level too small for the parameters).
        """
        images, masks = self._pyramid(gray, mask)
        areas = [float(image.size) for image in images]
        groups = balanced_groups(areas, threads)
        parts = run_all([lambda group=group: self._run(group, images, masks) for group in groups])  # type: ignore[misc]
        by_level = {level: part for group, found in zip(groups, parts) for level, part in zip(group, found)}
        points, descriptors, responses, sizes = zip(*(by_level[level] for level in range(len(images))))
        return np.concatenate(points), np.concatenate(descriptors), np.concatenate(responses), np.concatenate(sizes)

    def _pyramid(
        self, gray: NDArray[np.uint8], mask: NDArray[np.uint8] | None
    ) -> tuple[list[NDArray[np.uint8]], list[NDArray[np.uint8] | None]]:
        """ORB's pyramid: each level resized from the one before, the mask kept where it stays 255."""
        images, masks = [gray], [mask]
        height, width = gray.shape
        for scale in self.scales[1:]:
            size = (round(width / float(scale)), round(height / float(scale)))  # cvRound: half to even
            images.append(np.asarray(cv2.resize(images[-1], size, interpolation=cv2.INTER_LINEAR_EXACT), np.uint8))
            previous = masks[-1]
            if previous is not None:
                resized = cv2.resize(previous, size, interpolation=cv2.INTER_LINEAR_EXACT)
                masks.append(np.asarray(cv2.threshold(resized, 254, 0, cv2.THRESH_TOZERO)[1], np.uint8))
            else:
                masks.append(None)
        return images, masks

    def _run(self, group: list[int], images: list[NDArray[np.uint8]], masks: list[NDArray[np.uint8] | None]) -> list[LevelArrays]:
        return [self._run_level(level, images[level], masks[level]) for level in group]

    def _run_level(self, level: int, image: NDArray[np.uint8], mask: NDArray[np.uint8] | None) -> LevelArrays:
        """One level: a one-level ORB, its keypoints scaled to the full image as ORB does."""
        scale = self.scales[level]
        keypoints, descriptors = self._levels[level].detectAndCompute(image, mask) if self.budgets[level] > 0 else ((), None)
        if descriptors is None or not keypoints:
            empty = np.zeros(0, np.float32)
            return np.zeros((0, 2), np.float32), np.zeros((0, 32), np.uint8), empty, empty
        points = np.asarray(cv2.KeyPoint.convert(keypoints), dtype=np.float32).reshape(-1, 2) * scale
        responses = np.array([k.response for k in keypoints], dtype=np.float32)
        sizes = np.full(len(keypoints), np.float32(PATCH_SIZE) * scale, dtype=np.float32)
        return points, np.asarray(descriptors, np.uint8), responses, sizes
