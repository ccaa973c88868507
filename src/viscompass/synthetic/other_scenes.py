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
* ``pattern``: repetitive synthetic texture (checkerboards, stripes, a tiled random patch) under
  a random perspective: many matches to repeated map texture, none of them a consistent direction;
* ``photo``: crops of ordinary photographs of other places (the user's own folder, ``eval
  --negatives DIR``): the centre, mirrored, and rotated, zoomed crops;
* ``noise``: white noise, smoothed noise at several scales and a flat grey frame (a covered
  lens, a dark hall, motion blur).

Panoramas are also rendered mirrored (``panorama:NAME~mirrored``) and aerial crops are flipped
at random: the same textures in another geometry, the hardest negatives (a mirrored scene keeps
every local patch, only their arrangement is wrong).

Each view carries the heading it was rendered at (panorama views) so that
:func:`explains_scene` can tell whether a map *does* contain that scene after all (then its
views are not negatives): the map's headings of such views differ from the rendered ones by
one constant offset.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from ..camera import CameraModel
from ..data import DEFAULT_AERIAL, DEFAULT_PANORAMA, data_path
from ..errors import InvalidImageError, ViscompassError
from ..geometry import angle_diff, wrap_2pi
from ..images import read_image
from .panorama.views import random_jitter, render_view

#: The kinds of other-scene views, in the order :func:`render_other_scenes` renders them.
KINDS = ("panorama", "aerial", "pattern", "photo", "noise")
#: How a mirrored panorama's source is named: ``panorama:NAME~mirrored``.
MIRRORED = "~mirrored"
#: Image file suffixes a folder of negatives is read for.
PHOTO_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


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
        image = _crop(photo, camera, centre, angle, scale)
        if rng.uniform() < 0.5:  # the same ground seen in a mirror: same patches, another layout
            image = np.ascontiguousarray(image[:, ::-1])
        out.append(OtherView(f"{source}#{i}", source, image))
    return out


def _crop(
    photo: NDArray[np.uint8], camera: CameraModel, centre: tuple[float, float], angle: float, scale: float
) -> NDArray[np.uint8]:
    """The camera-sized window of ``photo`` around ``centre``, rotated by ``angle`` (deg) and scaled."""
    affine = cv2.getRotationMatrix2D(centre, angle, scale)
    affine[:, 2] += np.array([camera.width / 2.0, camera.height / 2.0]) - np.array(centre)
    image = cv2.warpAffine(photo, affine, (camera.width, camera.height), borderMode=cv2.BORDER_REFLECT)
    return np.asarray(image, dtype=np.uint8)


def photo_views(
    photo: NDArray[np.uint8], camera: CameraModel, count: int, rng: np.random.Generator, source: str
) -> list[OtherView]:
    """``count`` views of an ordinary photograph: the centre crop covering the camera's frame,
    its mirror image, then crops rotated by up to 20 degrees, zoomed 1-2x and mirrored at random."""
    photo = photo if photo.ndim == 3 else np.asarray(cv2.cvtColor(photo, cv2.COLOR_GRAY2BGR), dtype=np.uint8)
    h, w = photo.shape[:2]
    cover = max(camera.width / w, camera.height / h)
    out = []
    for i in range(count):
        if i < 2:
            image = _crop(photo, camera, (w / 2.0, h / 2.0), 0.0, cover)
        else:
            zoom = float(rng.uniform(1.0, 2.0))
            centre = (float(rng.uniform(0.5 - 0.5 / zoom, 0.5 + 0.5 / zoom) * w), float(rng.uniform(0.4, 0.6) * h))
            image = _crop(photo, camera, centre, float(rng.uniform(-20.0, 20.0)), cover * zoom)
        if i == 1 or (i > 1 and rng.uniform() < 0.5):
            image = np.ascontiguousarray(image[:, ::-1])
        out.append(OtherView(f"{source}#{i}", source, image))
    return out


def pattern_views(camera: CameraModel, count: int, rng: np.random.Generator) -> list[OtherView]:
    """``count`` frames of repetitive texture under a random perspective: a checkerboard, stripes,
    and a random patch tiled (repeated texture matches repeated map texture many times)."""
    width, height = camera.width, camera.height
    out = []
    for i in range(count):
        period = int(rng.integers(8, 40))
        canvas = (2 * height, 2 * width)
        yy, xx = np.mgrid[: canvas[0], : canvas[1]]
        kind = i % 3
        if kind == 0:
            texture = (((yy // period) + (xx // period)) % 2 * 255).astype(np.uint8)
        elif kind == 1:
            texture = ((np.sin(2.0 * math.pi * (xx * math.cos(i) + yy * math.sin(i)) / period) > 0) * 255).astype(np.uint8)
        else:
            cell = rng.integers(0, 256, (period, period), dtype=np.uint8)
            patch = np.asarray(cv2.resize(cell, (2 * period, 2 * period), interpolation=cv2.INTER_NEAREST), dtype=np.uint8)
            texture = np.tile(patch, (canvas[0] // (2 * period) + 1, canvas[1] // (2 * period) + 1))[: canvas[0], : canvas[1]]
        corners = np.array([[0, 0], [canvas[1], 0], [canvas[1], canvas[0]], [0, canvas[0]]], dtype=np.float32)
        shift = rng.uniform(-0.25, 0.25, (4, 2)) * np.array([width, height])
        frame = np.array([[0, 0], [width, 0], [width, height], [0, height]], dtype=np.float64)
        target = np.float32(1.5 * (frame + shift) - 0.25 * np.array([width, height]))  # beyond the frame on every side
        warp = cv2.getPerspectiveTransform(corners, target)
        grey = cv2.warpPerspective(texture, warp, (width, height), borderMode=cv2.BORDER_REFLECT)
        tint = rng.uniform(0.5, 1.0, 3)
        image = np.clip(grey[:, :, None].astype(np.float64) * tint + rng.normal(0.0, 4.0, (height, width, 3)), 0, 255)
        out.append(OtherView(f"pattern#{i}", "pattern", image.astype(np.uint8)))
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
    views: int = 16,
    noise: int = 8,
    seed: int = 0,
    patterns: int = 8,
    photos: Sequence[Path] = (),
    photo_views_each: int = 4,
    mirrored: bool = True,
    on_bad: Callable[[Path, str], object] | None = None,
) -> list[OtherView]:
    """Views of other scenes as ``camera`` would see them: ``views`` per panorama (and as many of
    it mirrored, with ``mirrored``) and per aerial photo (defaults: the shipped CC0 ones),
    ``patterns`` frames of repetitive texture, ``photo_views_each`` views of each of ``photos``
    (e.g. the user's folder of other places), and ``noise`` noise frames.

    Raises :class:`~viscompass.errors.InvalidImageError` for a file that is not a readable image,
    except one of ``photos`` when ``on_bad`` is given: it is told ``(path, reason)`` and skipped."""
    rng = np.random.default_rng(seed)
    out: list[OtherView] = []
    for path in panoramas if panoramas is not None else [data_path(DEFAULT_PANORAMA)]:
        image = read_image(path)
        out += panorama_views(image, camera, views, rng, f"panorama:{Path(path).stem}")
        if mirrored:
            out += panorama_views(
                np.ascontiguousarray(image[:, ::-1]), camera, views, rng, f"panorama:{Path(path).stem}{MIRRORED}"
            )
    for path in aerials if aerials is not None else [data_path(DEFAULT_AERIAL)]:
        out += aerial_views(read_image(path), camera, views, rng, f"aerial:{Path(path).stem}")
    out += pattern_views(camera, patterns, rng)
    for path in photos:
        try:
            photo = read_image(path)
        except InvalidImageError as exc:
            if on_bad is None:
                raise
            on_bad(Path(path), str(exc))
            continue
        out += photo_views(photo, camera, photo_views_each, rng, f"photo:{Path(path).name}")
    return out + noise_views(camera, noise, rng)


def photo_files(folder: Path) -> list[Path]:
    """The image files directly in ``folder`` (by suffix, sorted).

    Raises :class:`~viscompass.errors.ViscompassError` when ``folder`` is not a folder or holds no image."""
    if not folder.is_dir():
        raise ViscompassError(f"negatives folder {folder} is not a folder: give a folder of images of other scenes")
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in PHOTO_SUFFIXES)
    if not files:
        raise ViscompassError(
            f"negatives folder {folder} holds no image ({', '.join(PHOTO_SUFFIXES)}): add photographs of other scenes"
        )
    return files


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
