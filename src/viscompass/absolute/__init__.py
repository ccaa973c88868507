"""The map-based absolute compass (Baumann et al., *Visual Compass for Mobile Robot Orientation Estimation*).

Record a :class:`FeatureMap` from images at known headings (:func:`build_feature_map`, or
:func:`viscompass.io.map_views` over a dataset folder, then :func:`finished_map` for landmarks and
:func:`compact_map` to drop duplicates), save and load it (:func:`save_map`, :func:`load_map`), and
ask an :class:`AbsoluteCompass` for each image's heading, confidence and field side.
"""

from .calibration import ConfidenceCalibration, fit_calibration
from .compaction import compact_map
from .compass import AbsoluteCompass, CompassSettings, Prediction
from .estimators import HeadingEstimate, field_side_probability, seed_estimate, vote_estimate
from .feature_map import FeatureMap, MapView, build_feature_map
from .landmarks import finished_map
from .learning import LearningCompass, LearningSettings
from .mapfile import load_map, save_map, sign_map

__all__ = [
    "AbsoluteCompass",
    "CompassSettings",
    "ConfidenceCalibration",
    "FeatureMap",
    "HeadingEstimate",
    "LearningCompass",
    "LearningSettings",
    "MapView",
    "Prediction",
    "build_feature_map",
    "compact_map",
    "field_side_probability",
    "finished_map",
    "fit_calibration",
    "load_map",
    "save_map",
    "seed_estimate",
    "sign_map",
    "vote_estimate",
]
