"""Pinhole views and dataset folders rendered from a real 360-degree photograph (one standpoint, no parallax)."""

from .dataset import PanoramaSets, render_panorama_dataset, render_panorama_sets
from .views import ViewJitter, random_jitter, render_view

__all__ = ["PanoramaSets", "ViewJitter", "random_jitter", "render_panorama_dataset", "render_panorama_sets", "render_view"]
