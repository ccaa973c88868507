"""A map that learns while running (Baumann et al., section 5.1, second future-work item).

The hall changes between map recording and the game (people, banners, light), and the robot
stands where the map was never recorded. When the fused heading is confident, the features of
the current frame that matched nothing are added to the map with the bearing the fused heading
gives them (``heading + image bearing``), so later frames from around here find them.

What keeps it from going wrong:

* **a guard against learning from a wrong heading**: only when the fused belief is confident
  (std and flip probability below limits) *and* this frame's own compass answer agrees with it;
  after an unsignalled kidnap the two disagree and nothing is learned;
* **bounded size**: at most ``max_learned`` learned features, ``max_per_frame`` per frame (the
  strongest detector responses);
* **aging**: a learned feature not matched again within ``max_age`` seconds is dropped (a person
  who walked away), and when full the least recently matched go first.

The base map is never changed. The search index is rebuilt every ``rebuild_every`` learning
frames, not per frame. Off by default (``viscompass fuse`` does not learn; the walk benchmark
measures it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ..camera import CameraModel
from ..geometry import angle_diff, wrap_2pi
from .compass import AbsoluteCompass, CompassSettings, Detections, Prediction
from .feature_map import FeatureMap, MapImage


@dataclass(frozen=True)
class LearningSettings:
    max_learned: int = 4000
    max_per_frame: int = 150
    max_age: float = 60.0  # s
    max_fused_std: float = math.radians(2.0)
    max_flip_probability: float = 0.01
    max_disagreement: float = math.radians(5.0)
    min_confidence: float = 0.5
    rebuild_every: int = 10


@dataclass
class _Learned:
    descriptors: NDArray
    world_bearings: NDArray[np.float64]
    image_bearings: NDArray[np.float32]
    elevations: NDArray[np.float32]
    points: NDArray[np.float32]
    last_hit: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.world_bearings.shape[0])

    def keep(self, mask: NDArray[np.bool_]) -> None:
        for name in ("descriptors", "world_bearings", "image_bearings", "elevations", "points", "last_hit"):
            setattr(self, name, getattr(self, name)[mask])


class LearningCompass:
    """An :class:`AbsoluteCompass` over a base map plus features learned while running."""

    def __init__(
        self,
        base: FeatureMap,
        compass_settings: CompassSettings | None = None,
        camera: CameraModel | None = None,
        settings: LearningSettings = LearningSettings(),
    ) -> None:
        self.base = base
        self.compass_settings = compass_settings or CompassSettings()
        self.settings = settings
        self.compass = AbsoluteCompass(base, self.compass_settings, camera=camera)
        self.camera = self.compass.camera
        d = base.descriptors
        self.learned = _Learned(
            np.empty((0,) + d.shape[1:], d.dtype),
            np.empty(0),
            np.empty(0, np.float32),
            np.empty(0, np.float32),
            np.empty((0, 2), np.float32),
            np.empty(0),
        )
        self._indexed = 0  # learned features in the current index
        self._frames_since_rebuild = 0
        self._last: tuple[Detections, Prediction] | None = None
        self.added_total = 0
        self.refused_frames = 0

    def predict(self, image: NDArray, t: float) -> Prediction:
        """Predict ``image`` taken at ``t`` (s) and note which learned features it matched."""
        detections = self.compass.detect(image)
        prediction = self.compass.predict_features(detections)
        learned_rows = prediction.matched_map_rows - len(self.base)
        hit = learned_rows[(learned_rows >= 0) & (learned_rows < self._indexed)]
        self.learned.last_hit[hit] = t
        self._last = (detections, prediction)
        return prediction

    def learn(self, t: float, heading: float, heading_std: float, flip_probability: float) -> int:
        """Add the last frame's unmatched features with the fused heading (rad); returns how many."""
        if self._last is None:
            return 0
        detections, prediction = self._last
        s = self.settings
        own = prediction.heading
        if (
            heading_std > s.max_fused_std
            or flip_probability > s.max_flip_probability
            or own is None
            or prediction.confidence < s.min_confidence
            or abs(float(angle_diff(own, heading))) > s.max_disagreement
        ):
            self.refused_frames += 1
            self._frames_since_rebuild += 1  # aging goes on while nothing is learned
            if self._frames_since_rebuild >= s.rebuild_every and len(self.learned):
                self.rebuild(t)
            return 0
        unmatched = np.ones(len(detections.features), dtype=bool)
        unmatched[prediction.matched_features] = False
        idx = np.flatnonzero(unmatched)
        idx = idx[np.argsort(-detections.features.responses[idx])][: s.max_per_frame]
        if idx.size:
            f = detections.features
            new = _Learned(
                f.descriptors[idx],
                wrap_2pi(heading + detections.bearings[idx]),
                detections.bearings[idx].astype(np.float32),
                detections.elevations[idx].astype(np.float32),
                f.points[idx].astype(np.float32),
                np.full(idx.size, t),
            )
            for name in ("descriptors", "world_bearings", "image_bearings", "elevations", "points", "last_hit"):
                setattr(self.learned, name, np.concatenate([getattr(self.learned, name), getattr(new, name)]))
            self.added_total += int(idx.size)
        self._last = None  # a frame is learned from once
        self._frames_since_rebuild += 1
        if self._frames_since_rebuild >= s.rebuild_every:
            self.rebuild(t)
        return int(idx.size)

    def rebuild(self, t: float) -> None:
        """Drop aged features, bound the size, and rebuild the search index over base + learned."""
        s = self.settings
        self.learned.keep(t - self.learned.last_hit <= s.max_age)
        if len(self.learned) > s.max_learned:
            newest = np.argsort(-self.learned.last_hit, kind="stable")[: s.max_learned]
            mask = np.zeros(len(self.learned), bool)
            mask[newest] = True
            self.learned.keep(mask)
        self.compass = AbsoluteCompass(self.current_map(), self.compass_settings, camera=self.camera)
        self._indexed = len(self.learned)
        self._frames_since_rebuild = 0

    def current_map(self) -> FeatureMap:
        """The base map plus the learned features (one pseudo-image ``learned``; no landmarks)."""
        base, new = self.base, self.learned
        images = list(base.images) + [MapImage("learned", 0.0, None, None, 0, len(new))]
        landmarks = base.landmarks
        if landmarks is not None:  # learned features are bearing-only
            landmarks = replace(landmarks, ids=np.concatenate([landmarks.ids, np.full(len(new), -1, np.int32)]))
        return replace(
            base,
            descriptors=np.concatenate([base.descriptors, new.descriptors]),
            world_bearings=np.concatenate([base.world_bearings, new.world_bearings]),
            image_bearings=np.concatenate([base.image_bearings, new.image_bearings]),
            elevations=np.concatenate([base.elevations, new.elevations]),
            points=np.concatenate([base.points, new.points]),
            image_ids=np.concatenate([base.image_ids, np.full(len(new), len(base.images), np.int32)]),
            images=images,
            landmarks=landmarks,
        )
