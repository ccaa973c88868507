"""Pinhole views and dataset folders rendered from a real 360-degree photograph (one standpoint, no parallax)."""

from .dataset import render_panorama_dataset
from .views import ViewJitter, random_jitter, render_view

__all__ = ["ViewJitter", "random_jitter", "render_panorama_dataset", "render_view"]
