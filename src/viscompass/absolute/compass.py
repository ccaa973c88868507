"""The absolute compass: image -> features -> matches -> per-match votes -> heading.

A thin class over the functional pieces: it holds the map's search index, the detector that
made the map, and the query camera, and keeps the per-stage timings that ``bench`` reports.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..camera import CameraModel, CameraMount
from ..errors import ViscompassError
from ..features import Features, detector_from_spec
from ..geometry import angle_diff, wrap_2pi
from ..matching import DEFAULT_RATIO, DescriptorIndex, Neighbours, consistent_ratio_test, ratio_test
from .calibration import ConfidenceCalibration
from .coarse_position import RecordingPositions
from .estimators import (
    DEFAULT_EVIDENCE_SCALE,
    DEFAULT_INLIER_WINDOW,
    DEFAULT_MAX_WINDOW,
    DEFAULT_RIVAL_DISTANCE,
    HeadingEstimate,
    field_side_probability,
    seed_estimate,
    vote_estimate,
)
from .feature_map import FeatureMap, with_attitude
from .pose3d import MIN_INLIERS, Pose3D, solve_pose3d, triangulate_tracks
from .pose6d import attitude_step, body_rays, ransac_pnp, solve_pose6d
from .pose_estimator import VERIFIED_INLIERS, PoseAnswer, solve_pose

ESTIMATORS = ("default", "seed")
#: Measured in ``benchmarks/README.md`` (elevation study).
DEFAULT_ELEVATION_PRIOR = (0.0, 15.0, 0.05)
#: A pose whose heading std is wider than this (a near-degenerate geometry) does not replace
#: the bearing votes' answer (rad). Measured: on fountain-P11 such poses (6-8 degrees std,
#: 15-22 inliers) were up to 19 degrees off, worse than the votes.
MAX_POSE_STD = math.radians(5.0)
#: A six-degree-of-freedom pose whose solved attitude is further than this from the assumed one
#: (the mount's) is refused (rad): a camera tilted by more is not a robot's, the matches are wrong.
MAX_TILT_CHANGE = math.radians(30.0)
#: A solved attitude this close to the mount's (rad) is the mount's: camera-model error alone
#: tilts a six-degree-of-freedom pose by a few tenths of a degree.
TILT_AGREEMENT = math.radians(0.5)
#: The share of :func:`mount_agrees`'s bounds within which a one-step prediction of the 6-DOF
#: attitude (:func:`~viscompass.absolute.pose6d.attitude_step`) skips the 6-DOF refinement. The
#: step is within 0.03 degree of the full solve near the mount's attitude but falls short on
#: large tilts, hence half the bounds (``docs/pose3d.md``, ``benchmarks/pose6d_shortcut.py``).
MOUNT_FIT_MARGIN = 0.5
#: A frame whose 6-DOF RANSAC tilt (before refinement) is further than this from the mount's
#: (rad) goes straight to the 6-DOF refinement (a hand-held photograph): trying the gravity-aware
#: pose first would only cost its solve. Measured: 98 % of the rendered hall's level views are
#: within it (median 0.07, 95th percentile 0.47 degree). Past it a frame takes the 6-DOF path.
RANSAC_LEVEL = math.radians(1.0)
#: A raw confidence below this is a weak answer. On a multi-position map the default estimator
#: matches a view that only the bearing votes answered, weakly, again with Lowe's ratio threshold
#: loosened by :data:`RATIO_RELAXATION`, and keeps the second answer when it is a pose
#: (:data:`POSE_METHODS`) more confident than the first: a pose is verified by the geometry of
#: its inliers, so the wrong matches a looser test lets in cost it little, where the bearing
#: votes would take their chance agreement for evidence. A weak pose is kept as it is (matched
#: again, such poses came out more confident but less accurate). On the five-position hall
#: (ORB) the views it answers are near the goals and boards, whose near features match badly
#: across recording positions (``docs/results.md``).
WEAK_CONFIDENCE = 0.1
RATIO_RELAXATION = 0.05
POSE_METHODS = ("pose3d", "pose")
#: The second try is made only when the loosened test adds matches on at least this many
#: landmarks (a minimal set of the planar pose, plus one to verify it): with fewer, a new pose
#: would rest on the landmarks the first try had. Measured on the five-position hall (ORB): it
#: skips a third of the second tries (a fifth of their CPU) and no view's answer within 45 degrees.
MIN_NEW_LANDMARKS = 4


@dataclass(frozen=True)
class CompassSettings:
    """Options of :class:`AbsoluteCompass`.

    estimator : ``default`` (robust vote of ``map bearing - image bearing``) or ``seed``.
    ratio : Lowe's ratio threshold.
    min_elevation : horizon mask (rad): keep only features whose ray is at least this far above
        the horizon, in the map and in the image; ``None`` keeps all.
    matcher : ``auto``, ``approx``, ``exact`` or ``opencv`` (see :class:`viscompass.matching.DescriptorIndex`).
    max_features : feature budget per query image; ``None`` takes the map's.
    calibrated : report the map's calibrated confidence for this estimator when it has one
        (``viscompass eval --calibrate`` stores it); the raw value stays in ``raw_confidence``.
    elevation_prior : ``(low, high, floor)`` in degrees, degrees, weight: the default
        estimator weighs each match's vote by the elevation of its map feature, ``floor`` at
        ``low`` and below, rising linearly to 1 at ``high``; ``None`` weighs all votes alike.
        Paper section 3.1: distant features are best and features on the field carry no
        information. Low features are near ones (boards, goals, the field), whose bearing
        shifts most when the robot is away from where the map was recorded; high ones are
        walls and ceiling far away. Unlike the horizon mask, nothing is discarded.
    use_landmarks : with a multi-position map, solve heading and position from matched
        triangulated landmarks (falling back to the bearing votes when too few match).
    use_points3d : with landmarks, first solve the camera's 3-D pose from matches to the
        landmarks' 3-D points (:mod:`viscompass.absolute.pose3d`, gravity-aware with the frame's
        attitude); the planar landmark pose and the votes are the fallbacks.
    use_pose6d : for a frame without its own attitude, solve the 3-D pose with the attitude
        free (six degrees of freedom, :mod:`viscompass.absolute.pose6d`) instead of assuming
        the mount's pitch and roll.
    """

    estimator: str = "default"
    ratio: float = DEFAULT_RATIO
    min_elevation: float | None = None
    matcher: str = "auto"
    max_features: int | None = None
    inlier_window: float = DEFAULT_INLIER_WINDOW
    evidence_scale: float = DEFAULT_EVIDENCE_SCALE
    calibrated: bool = True
    elevation_prior: tuple[float, float, float] | None = DEFAULT_ELEVATION_PRIOR
    use_landmarks: bool = True
    use_points3d: bool = True
    use_pose6d: bool = True

    def __post_init__(self) -> None:
        if self.estimator not in ESTIMATORS:
            raise ViscompassError(f"unknown estimator {self.estimator!r}; choose one of {', '.join(ESTIMATORS)}")
        if not 0.0 < self.ratio <= 1.0:
            raise ViscompassError(f"ratio threshold {self.ratio} is out of range; give a value in (0, 1]")


@dataclass(frozen=True)
class Detections:
    """Features of one image with their bearings and elevations in the robot frame (rad)."""

    features: Features
    bearings: NDArray[np.float64]
    elevations: NDArray[np.float64]
    #: (N, 3) unit rays in the levelled robot frame, and the focal length (px) of the camera
    rays: NDArray[np.float64] | None = field(default=None, repr=False)
    focal_px: float = 0.0
    #: the mount the rays were computed with, and whether its pitch and roll are the frame's own
    mount: CameraMount = field(default_factory=CameraMount)
    attitude_known: bool = False


class Stage(NamedTuple):
    """What the estimate stage found for one set of matches (the estimate before calibration)."""

    estimate: HeadingEstimate
    position: tuple[float, float] | None
    position_cov: NDArray[np.float64] | None
    method: str
    query: NDArray[np.intp]  # the matched detections
    matched: NDArray[np.intp]  # their rows of the searched map
    votes: NDArray[np.float64]


@dataclass(frozen=True)
class Prediction:
    """The compass's answer for one image, with per-stage timings (seconds) and match data."""

    estimate: HeadingEstimate
    n_features: int
    detect_s: float
    match_s: float
    estimate_s: float
    points: NDArray[np.float32] = field(repr=False)  # (M, 2) matched query pixels
    votes: NDArray[np.float64] = field(repr=False)  # (M,) heading each match votes for (rad)
    raw_confidence: float = 0.0  # the estimator's confidence before calibration
    position: tuple[float, float] | None = None  # field position (m) when a pose was solved
    position_cov: NDArray[np.float64] | None = field(default=None, repr=False)  # 2x2 (m^2)
    method: str = "bearing"  # "pose3d" (3-D points), "pose" (planar landmarks), "bearing" (votes) or "none"
    #: (M,) which detections matched, and the map rows they matched (for the map learner)
    matched_features: NDArray[np.intp] = field(default_factory=lambda: np.empty(0, np.intp), repr=False)
    matched_map_rows: NDArray[np.intp] = field(default_factory=lambda: np.empty(0, np.intp), repr=False)

    @property
    def position_sigma(self) -> float | None:
        """Root of the mean of the position variances (m), when a pose was solved."""
        if self.position_cov is None:
            return None
        return math.sqrt(max(0.0, float(np.trace(self.position_cov)) / 2.0))

    @property
    def heading(self) -> float | None:
        return self.estimate.heading

    @property
    def heading_deg(self) -> float | None:
        h = self.estimate.heading
        return None if h is None else math.degrees(h)

    @property
    def confidence(self) -> float:
        return self.estimate.confidence


class AbsoluteCompass:
    """Heading and confidence of images against a :class:`FeatureMap`."""

    def __init__(
        self,
        feature_map: FeatureMap,
        settings: CompassSettings | None = None,
        camera: CameraModel | None = None,
        mask: NDArray[np.uint8] | None = None,
    ):
        self.map = feature_map
        self.settings = settings or CompassSettings()
        spec = dict(feature_map.detector)
        if self.settings.max_features is not None:
            spec = {"name": spec["name"], "params": {**spec.get("params", {}), "max_features": self.settings.max_features}}
        self.detector = detector_from_spec(spec)
        if camera is None:
            if not feature_map.cameras:
                raise ViscompassError("the map has no camera model; give one with --camera or --hfov")
            camera = feature_map.cameras[0]
        self.camera = camera
        self.mask = mask
        keep = np.ones(len(feature_map), dtype=bool)
        if self.settings.min_elevation is not None:
            keep &= feature_map.elevations >= self.settings.min_elevation
        self._map_rows = np.flatnonzero(keep)
        self._map_bearings = feature_map.world_bearings[self._map_rows]
        self._map_weights = elevation_weights(feature_map.elevations[self._map_rows], self.settings.elevation_prior)
        self.index = DescriptorIndex(feature_map.descriptors[self._map_rows], self.detector.norm, self.settings.matcher)
        self._seed_scale = max(1.0, feature_map.mean_features_per_image)
        table = feature_map.landmarks
        self._landmarks = table if (self.settings.use_landmarks and table is not None and len(table)) else None
        self._recording = RecordingPositions(feature_map, self._map_rows) if self._landmarks is not None else None
        points = triangulate_tracks(feature_map) if self._landmarks is not None and self.settings.use_points3d else None
        self._points3d = points if points is not None and len(points) else None
        entry = feature_map.calibration.get(self.settings.estimator) if self.settings.calibrated else None
        self.calibration = ConfidenceCalibration.from_dict(entry) if entry else None

    def detect(
        self, image: NDArray, camera: CameraModel | None = None, attitude: tuple[float, float] | None = None
    ) -> Detections:
        """Features of an image (after the horizon mask) with their bearings and elevations.

        ``camera`` overrides the compass's camera for this image (e.g. another robot's);
        ``attitude`` is the camera's ``(pitch, roll)`` for this image (rad; pitch > 0 looks
        down, roll > 0 puts the right side down), replacing the mount's (e.g. from an IMU and
        the head joints).
        """
        feats = self.detector.detect(image, self.mask)  # validates the image first
        camera = with_attitude((camera or self.camera).scaled_to(image.shape[1], image.shape[0]), attitude)
        rays = camera.rays(feats.points)
        bearing = np.arctan2(rays[:, 1], rays[:, 0])
        elevation = np.arctan2(rays[:, 2], np.hypot(rays[:, 0], rays[:, 1]))
        keep = np.isfinite(bearing) & np.isfinite(elevation)  # a calibration may not invert at the edges
        if self.settings.min_elevation is not None:
            keep &= elevation >= self.settings.min_elevation
        if not keep.all():
            feats, bearing, elevation, rays = feats.subset(keep), bearing[keep], elevation[keep], rays[keep]
        return Detections(feats, bearing, elevation, rays, float(camera.matrix[0]), camera.mount, attitude is not None)

    def predict(
        self,
        image: NDArray,
        camera: CameraModel | None = None,
        position_prior: tuple[float, float, float] | None = None,
        attitude: tuple[float, float] | None = None,
    ) -> Prediction:
        """Heading, confidence and field side of one image (colour or grey).

        ``camera`` overrides the compass's camera for this image; ``position_prior`` is
        ``(x, y, sigma)`` in metres, e.g. a localisation filter's estimate (used with landmarks);
        ``attitude`` is the camera's ``(pitch, roll)`` for this frame (rad, see :meth:`detect`).
        """
        t0 = time.perf_counter()
        detections = self.detect(image, camera, attitude)
        return self.predict_features(detections, detect_s=time.perf_counter() - t0, position_prior=position_prior)

    def predict_features(
        self, detections: Detections, detect_s: float = 0.0, position_prior: tuple[float, float, float] | None = None
    ) -> Prediction:
        """The match and estimate stages for :meth:`detect`'s output (reusable across
        compasses that share a detector, e.g. to compare estimators on the same detections)."""
        feats = detections.features
        t1 = time.perf_counter()
        if self.settings.estimator == "seed":  # the paper's: k = 2 and Lowe's test
            neighbours = self.index.knn(feats.descriptors, k=2)
            good = ratio_test(neighbours.distances, ratio=self.settings.ratio)
        else:
            neighbours = self.index.knn(feats.descriptors, k=3)
            good = consistent_ratio_test(neighbours, self._map_bearings, ratio=self.settings.ratio)
        t2 = time.perf_counter()
        stage = self._estimate(detections, neighbours, good, position_prior)
        if self._retries(stage):
            relaxed = consistent_ratio_test(neighbours, self._map_bearings, ratio=self.settings.ratio + RATIO_RELAXATION)
            if self._new_landmarks(neighbours.indices[relaxed & ~good, 0]) >= MIN_NEW_LANDMARKS:
                retry = self._estimate(detections, neighbours, relaxed, position_prior)
                if retry.method in POSE_METHODS and retry.estimate.confidence > stage.estimate.confidence:
                    stage = retry
        estimate, position, position_cov, method, query, matched, votes = stage
        raw_confidence = estimate.confidence
        if self.calibration is not None and estimate.heading is not None:
            estimate = calibrated_estimate(estimate, float(self.calibration(raw_confidence)), votes)
        t3 = time.perf_counter()
        return Prediction(
            estimate=estimate,
            n_features=len(feats),
            detect_s=detect_s,
            match_s=t2 - t1,
            estimate_s=t3 - t2,
            points=feats.points[query],
            votes=np.asarray(votes, dtype=np.float64),
            raw_confidence=raw_confidence,
            position=position,
            position_cov=position_cov,
            method=method,
            matched_features=query,
            matched_map_rows=self._map_rows[matched],
        )

    def _estimate(
        self,
        detections: Detections,
        neighbours: Neighbours,
        good: NDArray[np.bool_],
        position_prior: tuple[float, float, float] | None,
    ) -> Stage:
        """The estimate stage for the matches that passed the ratio test (``good``)."""
        feats, bearing = detections.features, detections.bearings
        query = np.flatnonzero(good)
        matched = neighbours.indices[query, 0]  # rows of the searched (possibly masked) map
        map_bearings = self._map_bearings[matched]
        if self.settings.estimator == "seed":
            votes = map_bearings
            estimate = seed_estimate(map_bearings, scale=self._seed_scale)
        else:
            votes = wrap_2pi(map_bearings - bearing[query])
            weights = None if self._map_weights is None else self._map_weights[matched]
            # copies of one observation count once in the confidence; all votes choose the heading
            observations = colocation_weights(feats.points[query], detections_cell(self.camera)) * shared_match_weights(matched)
            estimate = vote_estimate(
                votes,
                window=self.settings.inlier_window,
                evidence_scale=self.settings.evidence_scale,
                weights=weights,
                evidence_weights=observations,
                slopes=np.tan(detections.elevations[query]),
            )
        position, position_cov, method = None, None, "none" if estimate.heading is None else "bearing"
        answer3 = None
        if self._points3d is not None and self.settings.estimator == "default" and detections.rays is not None:
            answer3 = self._pose3d_answer(estimate, matched, detections, query, votes, position_prior)
        if answer3 is not None:
            estimate, position, position_cov, method = answer3
        elif self._landmarks is not None and self.settings.estimator == "default":
            estimate, position, position_cov, method = self._landmark_answer(
                estimate, matched, bearing[query], votes, position_prior, method
            )
        return Stage(estimate, position, position_cov, method, query, matched, votes)

    def _retries(self, stage: Stage) -> bool:
        """Whether a view is matched again with the ratio threshold loosened by
        :data:`RATIO_RELAXATION`: with the default estimator, on a map that can solve a pose, a
        view answered by the bearing votes alone (no pose) with a raw confidence below
        :data:`WEAK_CONFIDENCE`, when the loosened threshold is still at most 1."""
        return (
            self.settings.estimator == "default"
            and stage.method not in POSE_METHODS
            and stage.estimate.confidence < WEAK_CONFIDENCE
            and self.settings.ratio + RATIO_RELAXATION <= 1.0
            and (self._points3d is not None or self._landmarks is not None)
        )

    def _new_landmarks(self, matched: NDArray[np.intp]) -> int:
        """How many distinct landmarks the map rows ``matched`` (of the searched map) are on."""
        if self._landmarks is None:
            return 0
        ids = self._landmarks.ids[self._map_rows[matched]]
        return int(np.unique(ids[ids >= 0]).size)

    def _pose3d_answer(
        self,
        estimate: HeadingEstimate,
        matched: NDArray[np.intp],
        detections: Detections,
        query: NDArray[np.intp],
        votes: NDArray[np.float64],
        prior: tuple[float, float, float] | None,
    ) -> tuple[HeadingEstimate, tuple[float, float], NDArray[np.float64], str] | None:
        """The 3-D pose from matches to map points (one match per point), when it solves with a
        heading std within :data:`MAX_POSE_STD` and a centre inside the recording area (as the
        planar pose); else ``None``. Gravity-aware with the frame's attitude; without one, with
        the attitude free (``use_pose6d``), refused when the solved tilt is implausible."""
        assert self._points3d is not None and detections.rays is not None
        ids = self._points3d.ids[self._map_rows[matched]]
        on_point = np.flatnonzero(ids >= 0)
        _, first = np.unique(ids[on_point], return_index=True)
        pick = on_point[np.sort(first)]
        xyz, sigma, rays = self._points3d.xyz[ids[pick]], self._points3d.sigma[ids[pick]], detections.rays[query][pick]
        if detections.attitude_known or not self.settings.use_pose6d:
            pose = solve_pose3d(xyz, sigma, rays, detections.focal_px, prior=prior)
        else:
            pose, refused = self._pose_of_unknown_attitude(xyz, sigma, rays, detections, prior)
            if refused:
                return None  # no robot's camera tilts so: wrong matches agree on a pose
        if pose is None or pose.heading_std > MAX_POSE_STD:
            return None
        area = self._recording.area() if self._recording is not None else None
        if area is not None and not (area[0][0] <= pose.centre[0] <= area[1][0] and area[0][1] <= pose.centre[1] <= area[1][1]):
            return None  # outside where the map was recorded: a mirror configuration or wrong matches
        p_side = field_side_probability(pose.heading, pose.heading_std, pose.confidence, votes)
        answer = HeadingEstimate(
            pose.heading, pose.confidence, estimate.matches, float(pose.inliers.sum()), pose.heading_std, p_side, "pose3d"
        )
        return answer, (float(pose.centre[0]), float(pose.centre[1])), pose.cov[1:3, 1:3], "pose3d"

    def _pose_of_unknown_attitude(
        self,
        xyz: NDArray[np.float64],
        sigma: NDArray[np.float64],
        rays: NDArray[np.float64],
        detections: Detections,
        prior: tuple[float, float, float] | None,
    ) -> tuple[Pose3D | None, bool]:
        """The 3-D pose of a frame without its own attitude, and whether it was refused (the
        6-DOF solve found a tilt past :data:`MAX_TILT_CHANGE`: wrong matches agreed).

        The 6-DOF solve (:func:`solve_pose6d`) decides: a tilt within :func:`mount_agrees` of
        the mount's hands back to the tighter gravity-aware pose. A frame whose RANSAC tilt is
        within :data:`RANSAC_LEVEL` of the mount's (a robot's, nearly always) tries that pose
        first and skips the 6-DOF refinement when one Gauss-Newton step from it stays within
        :data:`MOUNT_FIT_MARGIN` of those bounds (:meth:`_mount_fits`)."""
        mount, focal = detections.mount, detections.focal_px
        body = body_rays(rays, mount)
        found = ransac_pnp(xyz, body, focal) if len(xyz) >= MIN_INLIERS else None
        if found is None:  # no 6-DOF pose: the gravity-aware one, as the 6-DOF solve would hand back
            return solve_pose3d(xyz, sigma, rays, focal, prior=prior), False
        solved = CameraMount.from_rotation(found[0])
        tried = float(np.hypot(solved.pitch - mount.pitch, solved.roll - mount.roll)) <= RANSAC_LEVEL
        level = solve_pose3d(xyz, sigma, rays, focal, prior=prior) if tried else None
        if (
            level is not None
            and level.heading_std <= MAX_POSE_STD
            and self._mount_fits(xyz, sigma, body, detections, level, prior)
        ):
            return level, False
        free = solve_pose6d(xyz, sigma, body, focal, mount_yaw=mount.yaw, prior=prior, found=found)
        if free is not None and free.attitude is not None and free.attitude_cov is not None:
            change = np.array([free.attitude[0] - mount.pitch, free.attitude[1] - mount.roll])
            if float(np.hypot(*change)) > MAX_TILT_CHANGE:
                return None, True
            if not mount_agrees(change, free.attitude_cov):
                return free, False
        # the mount's attitude is as good as known: the tighter 4-DOF pose
        return (level if tried else solve_pose3d(xyz, sigma, rays, focal, prior=prior)), False

    @staticmethod
    def _mount_fits(
        xyz: NDArray[np.float64],
        sigma: NDArray[np.float64],
        body: NDArray[np.float64],
        detections: Detections,
        level: Pose3D,
        prior: tuple[float, float, float] | None,
    ) -> bool:
        """Whether the gravity-aware pose ``level`` (the mount's attitude assumed) is what the
        six-degree-of-freedom solve would hand back to: one Gauss-Newton step from it
        (:func:`~viscompass.absolute.pose6d.attitude_step`) moves the attitude by less than
        :data:`MOUNT_FIT_MARGIN` of :func:`mount_agrees`'s bounds. Then the 6-DOF refinement
        is skipped; near or past the bounds it decides as before."""
        step = attitude_step(xyz, sigma, body, detections.focal_px, level, detections.mount, prior)
        return step is not None and mount_agrees(step[0], step[1], MOUNT_FIT_MARGIN)

    def _landmark_answer(
        self,
        estimate: HeadingEstimate,
        matched: NDArray[np.intp],
        bearings: NDArray[np.float64],
        votes: NDArray[np.float64],
        prior: tuple[float, float, float] | None,
        method: str,
    ) -> tuple[HeadingEstimate, tuple[float, float] | None, NDArray[np.float64] | None, str]:
        """The pose from matched landmarks when it beats the bearing votes; else the votes'
        estimate with its heading std widened by the parallax it cannot see."""
        assert self._landmarks is not None and self._recording is not None
        rows = self._map_rows[matched]
        area = self._recording.area()
        answer = solve_pose(self._landmarks, rows, bearings, prior=prior, area=area)
        if answer is None and prior is None and estimate.heading is not None:
            # no filter's estimate: the recording position the agreeing votes come from
            coarse = self._recording.coarse(matched, votes, estimate.heading, DEFAULT_MAX_WINDOW)
            if coarse is not None:
                answer = solve_pose(self._landmarks, rows, bearings, prior=coarse, area=area)
        if answer is not None and pose_beats_votes(answer, estimate):
            pose = answer.pose
            p_side = field_side_probability(pose.heading, pose.heading_std, answer.confidence, votes)
            estimate = HeadingEstimate(
                pose.heading, answer.confidence, estimate.matches, float(pose.inliers.sum()), pose.heading_std, p_side, "pose"
            )
            return estimate, (pose.x, pose.y), pose.cov[:2, :2], "pose"
        bearing_std = self._bearing_std(estimate, matched)
        if estimate.heading is not None and bearing_std > estimate.heading_std:
            p_side = field_side_probability(estimate.heading, bearing_std, estimate.confidence, votes)
            estimate = replace(estimate, heading_std=bearing_std, p_opponent_half=p_side)
        return estimate, None, None, method

    def _bearing_std(self, estimate: HeadingEstimate, matched: NDArray[np.intp]) -> float:
        """The votes' heading std widened by the parallax they cannot see (rad; ``matched`` are
        rows of the searched map); inf without an answer."""
        assert self._landmarks is not None and self._recording is not None
        if estimate.heading is None:
            return math.inf
        ids = self._landmarks.ids[self._map_rows[matched]]
        if np.any(ids >= 0):
            shift = self._recording.parallax_std(matched[ids >= 0], self._landmarks.xy[ids[ids >= 0]])
        else:  # no matched landmark tells how far the scene is: the map's typical distance does
            shift = self._recording.typical_parallax_std(self._landmarks.xy)
        return math.hypot(estimate.heading_std, shift)


def mount_agrees(change: NDArray[np.float64], cov: NDArray[np.float64], margin: float = 1.0) -> bool:
    """Whether a solved attitude's difference ``change`` (pitch, roll; rad) from the mount's is
    within :data:`TILT_AGREEMENT` or within 2 sigma of its covariance ``cov`` (2x2): then the
    mount's attitude explains the view as well, and the gravity-aware pose uses it. ``margin``
    scales both bounds (``margin`` x 0.5 degree, ``margin`` x 2 sigma)."""
    if float(np.hypot(*change)) <= margin * TILT_AGREEMENT:
        return True
    try:
        return float(change @ np.linalg.solve(cov + 1e-12 * np.eye(2), change)) <= (2.0 * margin) ** 2
    except np.linalg.LinAlgError:
        return False


def pose_beats_votes(answer: PoseAnswer, votes: HeadingEstimate) -> bool:
    """Whether the landmark pose replaces the bearing votes' answer.

    Bearing votes are biased by parallax, a pose verified by enough landmarks is not; but a
    pose whose heading std exceeds :data:`MAX_POSE_STD` (landmarks in a narrow cone) never
    replaces votes, and an unverified pose that disagrees with more confident votes loses.
    """
    if votes.heading is None:
        return True
    if answer.pose.heading_std > MAX_POSE_STD:
        return False
    verified = int(answer.pose.inliers.sum()) >= VERIFIED_INLIERS
    disagree = abs(float(angle_diff(answer.pose.heading, votes.heading))) > DEFAULT_RIVAL_DISTANCE
    return not (disagree and not verified and votes.confidence > answer.confidence)


def elevation_weights(elevations: NDArray[np.floating], prior: tuple[float, float, float] | None) -> NDArray[np.float64] | None:
    """Per-feature vote weights from elevations (rad) and ``(low_deg, high_deg, floor)``."""
    if prior is None:
        return None
    low, high, floor = prior
    if not (high > low and 0.0 <= floor <= 1.0):
        raise ViscompassError(f"elevation prior {prior} needs low < high and a floor in [0, 1]")
    ramp = (np.degrees(np.asarray(elevations, dtype=np.float64)) - low) / (high - low)
    return np.clip(ramp, floor, 1.0)


def detections_cell(camera: CameraModel) -> float:
    """Side (px) of the cells within which detections count as one: 1% of the image diagonal."""
    return max(2.0, 0.01 * math.hypot(camera.width, camera.height))


def colocation_weights(points: NDArray[np.floating], cell: float) -> NDArray[np.float64]:
    """Per-match weights ``1 / (matches in the same image cell)``: one corner found at several
    pyramid levels, or by several descriptors, is one observation, not several. Chance matches
    of another scene pile up exactly so (a textured patch matching one map patch), and without
    this a single patch would pass for agreeing evidence.

    Parameters
    ----------
    points : ndarray of float
        Matched image points (px), shape (M, 2).
    cell : float
        Cell side (px).

    Returns
    -------
    ndarray of float64
        Shape (M,), in ``(0, 1]``; each occupied cell sums to 1.

    Examples
    --------
    >>> colocation_weights(np.array([[10.0, 10.0], [11.0, 10.5], [50.0, 50.0]]), 8.0).tolist()
    [0.5, 0.5, 1.0]
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] == 0:
        return np.zeros(0)
    cells = np.floor(p / cell).astype(np.int64)
    cells -= cells.min(axis=0)
    width = int(cells[:, 1].max()) + 1
    if int(cells[:, 0].max()) < (1 << 62) // width:  # one integer per cell: a 1-D count, ~10x faster than axis=0
        return inverse_counts(cells[:, 0] * width + cells[:, 1])
    _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    return 1.0 / counts[inverse.ravel()].astype(np.float64)


def shared_match_weights(rows: NDArray[np.integer]) -> NDArray[np.float64]:
    """Per-match weights ``1 / (matches to the same map feature)``: repetitive texture (stripes,
    a fence, tiles) matches many image features to one map feature, and their votes agree
    because the features sit side by side; one map feature is one observation.

    Parameters
    ----------
    rows : ndarray of int
        The matched map rows, shape (M,).

    Returns
    -------
    ndarray of float64
        Shape (M,), in ``(0, 1]``; the matches of each map feature sum to 1.

    Examples
    --------
    >>> shared_match_weights(np.array([4, 7, 4, 4])).tolist()
    [0.3333333333333333, 1.0, 0.3333333333333333, 0.3333333333333333]
    """
    r = np.asarray(rows).ravel()
    if r.size == 0:
        return np.zeros(0)
    return inverse_counts(r)


#: :func:`inverse_counts` counts with a table (``np.bincount``) up to this many keys beyond 64 per
#: key given (a table of ~0.5 MB for a frame's matches); larger ones are sorted (``np.unique``).
DENSE_KEYS = 1 << 16


def inverse_counts(keys: NDArray[np.integer]) -> NDArray[np.float64]:
    """``1 / (how many of the keys equal this one)`` for each key (a non-empty 1-D integer array).

    Non-negative keys below ``DENSE_KEYS + 64 * len(keys)`` (image cells, map rows) are counted
    in a table, a tenth of the cost of the sort behind ``np.unique``; others are sorted. Both
    give the same integer counts.

    Examples
    --------
    >>> inverse_counts(np.array([3, 1, 3])).tolist()
    [0.5, 1.0, 0.5]
    >>> inverse_counts(np.array([-1, 1 << 40, -1])).tolist()
    [0.5, 1.0, 0.5]
    """
    if int(keys.min()) >= 0 and int(keys.max()) < DENSE_KEYS + 64 * keys.size:
        counts = np.bincount(keys)[keys]
    else:
        _, inverse, unique_counts = np.unique(keys, return_inverse=True, return_counts=True)
        counts = unique_counts[inverse.ravel()]
    return 1.0 / counts.astype(np.float64)


def calibrated_estimate(estimate: HeadingEstimate, confidence: float, votes: NDArray[np.float64]) -> HeadingEstimate:
    """The estimate with a calibrated confidence and the field side recomputed from it."""
    assert estimate.heading is not None
    p_side = field_side_probability(estimate.heading, estimate.heading_std, confidence, votes)
    return replace(estimate, confidence=confidence, p_opponent_half=p_side)
