"""Textures of the synthetic RoboCup hall: shipped photo crops and procedural surfaces.

The walls, the ceiling, the advertising boards and the people's clothes are crops of real CC0
photographs (``viscompass/data/hall/SOURCES.md``); :func:`build_shipped_textures` recreates
the shipped files from the project's panoramas::

    python -m viscompass.synthetic.hall.textures PANORAMA_DIR src/viscompass/data/hall

(``PANORAMA_DIR`` holds the source panoramas named in ``viscompass/data/hall/SOURCES.md``.)

The carpet, the field lines, the grey floor, the goal net and the people's silhouettes are
procedural (numpy + OpenCV drawing).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from ...data import data_path

#: Walls by the direction they face from the field: +x, +y, -x, -y.
WALL_NAMES = ("east", "north", "west", "south")
#: Board panel crops in ``boards.jpg``: size (w, h) and atlas layout (columns, rows).
PANEL_SIZE = (160, 64)
PANEL_GRID = (4, 6)
_WALL_ROWS = 200  # texture height of every wall (7 m of wall)

# Wall crops (file, x0, y0, w, h) in the source panorama, joined left to right as seen from the
# field. The bands span about 70 degrees of elevation around the horizon (no sky-only areas).
_WALL_CROPS: dict[str, tuple[tuple[str, int, int, int, int], ...]] = {
    "east": (("pmndrs-workshop.png", 0, 64, 229, 100),),
    "north": (("pmndrs-lab.png", 30, 64, 157, 100), ("pmndrs-lobby.png", 40, 64, 157, 100)),
    "west": (("blender-interior.png", 0, 128, 457, 200),),
    "south": (("pmndrs-warehouse.png", 100, 64, 157, 100), ("pmndrs-hall.png", 0, 64, 157, 100)),
}
_CEILING_CROP = ("pmndrs-hall.png", 0, 4, 512, 56)
# Sources of the board panels: (file, number of crops). Crops are drawn by a seeded search.
_PANEL_SOURCES = (
    ("blender-city.png", 3),
    ("blender-courtyard.png", 3),
    ("blender-studio.png", 2),
    ("blender-sunset.png", 2),
    ("blender-forest.png", 2),
    ("blender-interior.png", 2),
    ("pmndrs-esplanade.png", 2),
    ("pmndrs-city.png", 2),
    ("pmndrs-venice.png", 2),
    ("pmndrs-sunset.png", 2),
    ("pmndrs-apartment.png", 1),
    ("pmndrs-bridge.png", 1),
)


@dataclass(frozen=True)
class HallTextures:
    """The shipped photo textures (BGR uint8)."""

    walls: dict[str, NDArray[np.uint8]]
    ceiling: NDArray[np.uint8]
    panels: tuple[NDArray[np.uint8], ...]


@lru_cache(maxsize=1)
def load_hall_textures() -> HallTextures:
    """Read the textures shipped in ``viscompass/data/hall``."""
    walls = {name: _read(f"hall/wall_{name}.jpg") for name in WALL_NAMES}
    atlas = _read("hall/boards.jpg")
    w, h = PANEL_SIZE
    cols, rows = PANEL_GRID
    panels = tuple(atlas[r * h : (r + 1) * h, c * w : (c + 1) * w].copy() for r in range(rows) for c in range(cols))
    return HallTextures(walls=walls, ceiling=_read("hall/ceiling.jpg"), panels=panels)


def _read(name: str) -> NDArray[np.uint8]:
    image = cv2.imread(str(data_path(name)), cv2.IMREAD_COLOR)
    if image is None:  # pragma: no cover - packaging error
        raise FileNotFoundError(f"viscompass data file {name} is unreadable; reinstall viscompass")
    return cast(NDArray[np.uint8], image)  # IMREAD_COLOR: 8-bit BGR


# --------------------------------------------------------------------- shipped files
def build_shipped_textures(src: Path, out: Path, seed: int = 0) -> list[str]:
    """Crop the shipped textures from the panoramas in ``src`` into ``out``.

    Returns one line per board panel (atlas cell, source file, crop rectangle) for SOURCES.md.
    """
    out.mkdir(parents=True, exist_ok=True)
    params = [cv2.IMWRITE_JPEG_QUALITY, 85]
    for name, crops in _WALL_CROPS.items():
        parts = [_resize_to_height(_crop(src, *crop), _WALL_ROWS) for crop in crops]
        cv2.imwrite(str(out / f"wall_{name}.jpg"), np.concatenate(parts, axis=1), params)
    cv2.imwrite(str(out / "ceiling.jpg"), _crop(src, *_CEILING_CROP), params)
    rng = np.random.default_rng(seed)
    cells, lines = [], []
    for file, count in _PANEL_SOURCES:
        pano = _read_panorama(src, file)
        taken: list[tuple[int, int, int, int]] = []
        for _ in range(count):
            x0, y0, w, h = _textured_crop(pano, rng, taken)
            taken.append((x0, y0, w, h))
            cells.append(cv2.resize(pano[y0 : y0 + h, x0 : x0 + w], PANEL_SIZE, interpolation=cv2.INTER_AREA))
            lines.append(f"cell {len(cells) - 1}: {file} x={x0} y={y0} w={w} h={h}")
    cols, _ = PANEL_GRID
    rows = [np.concatenate(cells[i : i + cols], axis=1) for i in range(0, len(cells), cols)]
    cv2.imwrite(str(out / "boards.jpg"), np.concatenate(rows, axis=0), params)
    return lines


def _crop(src: Path, file: str, x0: int, y0: int, w: int, h: int) -> NDArray[np.uint8]:
    pano = _read_panorama(src, file)
    wrapped = np.concatenate([pano, pano], axis=1)  # crops may cross the seam
    return wrapped[y0 : y0 + h, x0 : x0 + w].copy()


def _read_panorama(src: Path, file: str) -> NDArray[np.uint8]:
    pano = cv2.imread(str(src / file), cv2.IMREAD_COLOR)
    if pano is None:
        raise FileNotFoundError(f"{src / file} is missing")
    return cast(NDArray[np.uint8], pano)  # IMREAD_COLOR: 8-bit BGR


def _resize_to_height(image: NDArray[np.uint8], height: int) -> NDArray[np.uint8]:
    width = round(image.shape[1] * height / image.shape[0])
    return cast(NDArray[np.uint8], cv2.resize(image, (width, height), interpolation=cv2.INTER_CUBIC))


def _textured_crop(
    pano: NDArray[np.uint8], rng: np.random.Generator, taken: list[tuple[int, int, int, int]]
) -> tuple[int, int, int, int]:
    """The most contrasted of 60 random crops near the horizon that do not overlap ``taken``."""
    hp, wp = pano.shape[:2]
    w = int(wp * 0.14)
    h = int(w * PANEL_SIZE[1] / PANEL_SIZE[0])
    grey = cv2.cvtColor(pano, cv2.COLOR_BGR2GRAY)
    best, best_score = (0, 0, w, h), -1.0
    for _ in range(60):
        x0 = int(rng.integers(0, wp - w))
        y0 = int(rng.integers(int(hp * 0.30), int(hp * 0.62) - h))
        if any(abs(x0 - x) < w and abs(y0 - y) < h for x, y, _, _ in taken):
            continue
        patch = grey[y0 : y0 + h, x0 : x0 + w]
        score = float(patch.std()) - 2.0 * max(0.0, float(patch.mean()) - 180.0)
        if score > best_score:
            best, best_score = (x0, y0, w, h), score
    return best


# --------------------------------------------------------------------- procedural
def periodic_noise(shape: tuple[int, int], sigma: float, rng: np.random.Generator) -> NDArray[np.float32]:
    """Gaussian-filtered white noise that tiles seamlessly, scaled to unit standard deviation."""
    white = rng.standard_normal(shape)
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.rfftfreq(shape[1])[None, :]
    kernel = np.exp(-2.0 * (math.pi * sigma) ** 2 * (fx**2 + fy**2))
    noise = np.fft.irfft2(np.fft.rfft2(white) * kernel, s=shape)
    return (noise / max(float(noise.std()), 1e-9)).astype(np.float32)


def carpet_texture(shape: tuple[int, int], rng: np.random.Generator) -> NDArray[np.float32]:
    """Artificial-turf green (BGR float) with a fine grain and faint large-scale patches."""
    fine = rng.standard_normal(shape).astype(np.float32)
    patches = periodic_noise(shape, 25.0, rng)
    base = np.array([40.0, 120.0, 50.0], np.float32)
    factor = 1.0 + 0.13 * fine + 0.05 * patches
    return base[None, None, :] * factor[:, :, None]


def grey_floor_texture(rng: np.random.Generator, size: int = 256) -> NDArray[np.uint8]:
    """A tileable grey floor (BGR), blotchy like concrete."""
    value = 125.0 + 9.0 * periodic_noise((size, size), 6.0, rng) + 5.0 * rng.standard_normal((size, size))
    return np.repeat(np.clip(value, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)


def field_line_segments(length: float, width: float) -> list[tuple[float, float, float, float]]:
    """Straight field lines (x0, y0, x1, y1) in metres of a kid-size field, point-symmetric."""
    a, b = length / 2.0, width / 2.0
    segments = [(-a, b, a, b), (-a, -b, a, -b), (0.0, -b, 0.0, b)]
    for s in (-1.0, 1.0):
        segments.append((s * a, -b, s * a, b))  # goal line
        for depth, half in ((1.0, 1.5), (2.0, 2.5)):  # goal area, penalty area
            x = s * (a - depth)
            segments += [(s * a, half, x, half), (s * a, -half, x, -half), (x, -half, x, half)]
        for cx in (s * (a - 1.5), 0.0):  # penalty mark and centre mark: 10 cm crosses
            segments += [(cx - 0.05, 0.0, cx + 0.05, 0.0), (cx, -0.05, cx, 0.05)]
    return segments


def field_texture(
    length: float,
    width: float,
    extent: tuple[float, float],
    texel: float,
    line_width: float,
    circle_diameter: float,
    rng: np.random.Generator,
) -> NDArray[np.uint8]:
    """Carpet with white lines over ``[-extent[0], extent[0]] x [-extent[1], extent[1]]``.

    Texture column ``(x + extent[0]) / texel - 0.5``, row ``(extent[1] - y) / texel - 0.5``.
    """
    shape = (round(2 * extent[1] / texel), round(2 * extent[0] / texel))
    carpet = carpet_texture(shape, rng)
    mask = np.zeros(shape, np.uint8)
    shift = 4
    scale = (1 << shift) / texel

    def px(x: float, y: float) -> tuple[int, int]:
        return round((x + extent[0]) * scale - 0.5 * (1 << shift)), round((extent[1] - y) * scale - 0.5 * (1 << shift))

    thickness = max(1, round(line_width / texel))
    for x0, y0, x1, y1 in field_line_segments(length, width):
        cv2.line(mask, px(x0, y0), px(x1, y1), 255, thickness, cv2.LINE_AA, shift)
    radius = round(circle_diameter / 2.0 * scale)
    cv2.circle(mask, px(0.0, 0.0), radius, 255, thickness, cv2.LINE_AA, shift)
    alpha = (mask.astype(np.float32) / 255.0)[:, :, None]
    white = 232.0 + 6.0 * rng.standard_normal(shape).astype(np.float32)[:, :, None]
    return np.clip(carpet * (1.0 - alpha) + white * alpha, 0, 255).astype(np.uint8)


def net_coverage(
    a: NDArray[np.float32], b: NDArray[np.float32], footprint: NDArray[np.float32], cell: float = 0.08, string: float = 0.012
) -> NDArray[np.float32]:
    """Opacity of a square-mesh net at in-plane coordinates (a, b) metres.

    Near the camera the strings are drawn sharp (edges softened over one pixel ``footprint``);
    when the mesh cell shrinks below a pixel the opacity tends to the strings' area fraction.
    """
    fp = np.maximum(footprint, 1e-4)

    def strings(c: NDArray[np.float32]) -> NDArray[np.float32]:
        dist = np.abs((c / cell + 0.5) % 1.0 - 0.5) * cell
        return np.clip((0.5 * string - dist) / fp + 0.5, 0.0, 1.0)

    sa, sb = strings(a), strings(b)
    sharp = sa + sb - sa * sb
    mean = 1.0 - (1.0 - string / cell) ** 2
    far = np.clip(fp / cell, 0.0, 1.0)
    return (sharp * (1.0 - far) + mean * far).astype(np.float32)


# --------------------------------------------------------------------- people
PERSON_HALF_WIDTH = 0.32  # m, half the billboard width for a 1.75 m person
PERSON_HEIGHT = 1.75
_PERSON_TEXEL = 0.0125


def person_mask(s: NDArray[np.float32], z: NDArray[np.float32]) -> NDArray[np.bool_]:
    """Silhouette of a standing person 1.75 m tall: head, torso, arms, legs.

    ``s`` is the horizontal offset from the body axis, ``z`` the height, both in metres.
    """
    a = np.abs(s)
    head = (s / 0.095) ** 2 + ((z - 1.63) / 0.115) ** 2 <= 1.0
    neck = (a < 0.05) & (z > 1.45) & (z < 1.56)
    shoulder = 0.21 - np.maximum(z - 1.40, 0.0) * 1.6
    torso = (a < shoulder) & (z > 0.85) & (z <= 1.50)
    arms = (a > 0.215) & (a < 0.29) & (z > 0.80) & (z < 1.40 - (a - 0.215) * 0.8)
    legs = (a > 0.015) & (a < 0.17) & (z >= 0.0) & (z <= 0.88)
    return head | neck | torso | arms | legs


def person_texture(shirt: NDArray[np.uint8], trousers: NDArray[np.uint8], skin: tuple[float, float, float]) -> NDArray[np.uint8]:
    """Clothes and skin of a person billboard (rows: top = head), from photo crops."""
    h = round(PERSON_HEIGHT / _PERSON_TEXEL)
    w = round(2 * PERSON_HALF_WIDTH / _PERSON_TEXEL)
    z = (h - 0.5 - np.arange(h, dtype=np.float32)) * _PERSON_TEXEL
    s = (np.arange(w, dtype=np.float32) + 0.5) * _PERSON_TEXEL - PERSON_HALF_WIDTH
    zz, ss = np.meshgrid(z, s, indexing="ij")
    top = cv2.resize(shirt, (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float32)
    bottom = 0.55 * cv2.resize(trousers, (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float32)
    out = np.where((zz > 0.86)[:, :, None], top, bottom)
    skin_zone = (zz > 1.48) | ((np.abs(ss) > 0.215) & (zz < 0.93))
    out[skin_zone] = np.asarray(skin, np.float32)
    hair = (zz > 1.69) | ((zz > 1.60) & (np.abs(ss) > 0.075))
    out[hair & (zz > 1.5)] = (30.0, 35.0, 45.0)
    return np.clip(out, 0, 255).astype(np.uint8)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: ``SRC_DIR OUT_DIR``; prints the board-panel provenance lines."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: python -m viscompass.synthetic.hall.textures PANORAMA_DIR OUT_DIR", file=sys.stderr)
        return 2
    for line in build_shipped_textures(Path(args[0]), Path(args[1])):
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
