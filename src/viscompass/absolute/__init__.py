"""The map-based absolute compass (seed paper ``000``: Baumann et al., RoboCup visual compass)."""

from .compass import AbsoluteCompass, Prediction
from .estimators import HeadingEstimate, field_side_probability, seed_estimate, vote_estimate
from .feature_map import FeatureMap, build_feature_map
from .mapfile import load_map, save_map

__all__ = [
    "AbsoluteCompass",
    "FeatureMap",
    "HeadingEstimate",
    "Prediction",
    "build_feature_map",
    "field_side_probability",
    "load_map",
    "save_map",
    "seed_estimate",
    "vote_estimate",
]
