"""Maps rendered from the shipped panorama, for tests."""

import math

from viscompass.absolute import MapView, build_feature_map
from viscompass.features import create_detector
from viscompass.synthetic.panorama import render_view


def make_map(panorama, camera, headings_deg, detector="orb", features=400, xy=(None, None), **params):
    views = [
        MapView(f"v{h:05.1f}.png", math.radians(h), (lambda h=h: render_view(panorama, camera, math.radians(h))), *xy)
        for h in headings_deg
    ]
    return build_feature_map(views, create_detector(detector, features, **params), camera, source="test")
