"""Views of scenes that are not in a map: what calibration needs as negatives.

A confidence calibrated only on views of the mapped scene never sees an image the map cannot
explain, so its lowest knot is the accuracy of the *worst in-map* views (often 0.6 or more) and
it lifts any raw confidence near 0 up to that floor. A localisation filter fed such answers
trusts a wrong heading. These renderers give the calibration views of other scenes, whose
heading is wrong by construction:

* ``panorama``: pinhole views of a 360-degree photograph at random headings with game-like
  disturbances (default: the shipped CC0 courtyard);
* ``aerial``: rotated, scaled crops of a nadir aerial photograph (default: the shipped CC0
  forest road), as a downward camera or a camera pointed at the ground sees it;
* ``noise``: white noise, smoothed noise at several scales and a flat grey frame (a covered
  lens, a dark hall, motion blur).

Each view carries the heading it was rendered at (panorama views) so that
:func:`explains_scene` can tell whether a map *does* contain that scene after all (then its
views are not negatives): the map's headings of such views differ from the rendered ones by
one constant offset.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from ..camera import CameraModel
from ..data import DEFAULT_AERIAL, DEFAULT_PANORAMA, data_path
from ..geometry import angle_diff, wrap_2pi
from ..images import read_image
from .panorama.views import random_jitter, render_view

#: The kinds of other-scene views, in the order :func:`render_other_scenes` renders them.
KINDS = ("panorama", "aerial", "noise")


@dataclass(frozen=True)
class OtherView:
    """One view of a scene that is not the map's.

    source : the scene's name (``panorama:blender-courtyard``, ``aerial:...``, ``noise``); the
        calibration groups its folds by it, so no scene calibrates itself.
    heading : the heading the view was rendered at (rad) for panorama views, else ``None``.
    """

    name: str
    source: str
    image: NDArray[np.uint8] = field(repr=False)
    heading: float | None = None


def panorama_views(
    panorama: NDArray[np.uint8], camera: CameraModel, count: int, rng: np.random.Generator, source: str
) -> list[OtherView]:
    """``count`` views at evenly spread headings (random start) with random game disturbances."""
    start = float(rng.uniform(0.0, 2.0 * math.pi))
    out = []
    for i in range(count):
        heading = float(wrap_2pi(start + 2.0 * math.pi * i / count))
        image = render_view(panorama, camera, heading, random_jitter(rng), rng)
        out.append(OtherView(f"{source}#{i}", source, image, heading))
    return out


def aerial_views(
    photo: NDArray[np.uint8], camera: CameraModel, count: int, rng: np.random.Generator, source: str
) -> list[OtherView]:
    """``count`` crops of a nadir photo, each rotated by a random angle and scaled by 0.5-1.5."""
    h, w = photo.shape[:2]
    out = []
    for i in range(count):
        angle = float(rng.uniform(0.0, 360.0))
        scale = float(rng.uniform(0.5, 1.5)) * max(camera.width / w, camera.height / h) * 1.5
        centre = (float(rng.uniform(0.3, 0.7) * w), float(rng.uniform(0.3, 0.7) * h))
        affine = cv2.getRotationMatrix2D(centre, angle, scale)
        affine[:, 2] += np.array([camera.width / 2.0, camera.height / 2.0]) - np.array(centre)
        image = cv2.warpAffine(photo, affine, (camera.width, camera.height), borderMode=cv2.BORDER_REFLECT)
        out.append(OtherView(f"{source}#{i}", source, np.asarray(image, dtype=np.uint8)))
    return out


def noise_views(camera: CameraModel, count: int, rng: np.random.Generator) -> list[OtherView]:
    """``count`` noise frames: white noise, noise smoothed at 1-8 px, and a flat grey frame."""
    shape = (camera.height, camera.width, 3)
    out = []
    for i in range(count):
        kind = i % 4
        if kind == 3:
            image = np.full(shape, int(rng.integers(20, 235)), np.float32) + rng.normal(0.0, 2.0, shape).astype(np.float32)
        else:
            image = rng.normal(0.0, 1.0, shape).astype(np.float32)
            if kind:
                image = np.asarray(cv2.GaussianBlur(image, (0, 0), float(rng.uniform(1.0, 8.0))), dtype=np.float32)
            image = 128.0 + 50.0 * image / max(float(image.std()), 1e-6)
        out.append(OtherView(f"noise#{i}", "noise", np.clip(image, 0, 255).astype(np.uint8)))
    return out


def render_other_scenes(
    camera: CameraModel,
    *,
    panoramas: Sequence[Path] | None = None,
    aerials: Sequence[Path] | None = None,
    views: int = 12,
    noise: int = 8,
    seed: int = 0,
) -> list[OtherView]:
    """Views of other scenes as ``camera`` would see them: ``views`` per panorama and per
    aerial photo (defaults: the shipped CC0 ones), and ``noise`` noise frames."""
    rng = np.random.default_rng(seed)
    out: list[OtherView] = []
    for path in panoramas if panoramas is not None else [data_path(DEFAULT_PANORAMA)]:
        out += panorama_views(read_image(path), camera, views, rng, f"panorama:{Path(path).stem}")
    for path in aerials if aerials is not None else [data_path(DEFAULT_AERIAL)]:
        out += aerial_views(read_image(path), camera, views, rng, f"aerial:{Path(path).stem}")
    return out + noise_views(camera, noise, rng)


def explains_scene(
    rendered: Sequence[float], predicted: Sequence[float | None], *, tolerance: float = math.radians(10.0), min_views: int = 3
) -> bool:
    """Whether a map's answers for views rendered at known headings of one scene agree with
    them up to one constant offset (then the map contains that scene and its views are no negatives).

    Parameters
    ----------
    rendered : sequence of float
        Headings the views were rendered at (rad).
    predicted : sequence of float or None
        The map's heading for each view (rad), ``None`` for no answer.
    tolerance : float, optional
        How close (rad) offsets must be to the common one.
    min_views : int, optional
        How many views must agree (and at least a third of the answered ones).

    Returns
    -------
    bool

    Examples
    --------
    >>> explains_scene([0.0, 1.0, 2.0, 3.0], [0.5, 1.5, 2.5, None])
    True
    >>> explains_scene([0.0, 1.0, 2.0, 3.0], [0.5, 0.1, 2.9, 1.0])
    False
    """
    offsets = np.array([angle_diff(p, r) for r, p in zip(rendered, predicted) if p is not None], dtype=np.float64)
    if offsets.size < min_views:
        return False
    agree = np.abs(angle_diff(offsets[:, None], offsets[None, :])) <= tolerance
    best = int(agree.sum(axis=1).max())
    return best >= min_views and 3 * best >= offsets.size
