"""A RoboCup kid-size hall rendered by ray casting, for evaluating the absolute compass.

Field frame: origin at the field centre, +x towards the opponent goal, +y left, z up, metres;
headings counter-clockwise from +x (radians here, degrees in files). The field (carpet, lines,
two identical goals) is point-symmetric and carries no heading information, as in the seed
paper; the advertising boards, walls and ceiling, textured with crops of real CC0 photographs
(:mod:`~viscompass.synthetic.hall.textures`), do.

Each pixel's ray comes from :meth:`CameraModel.rays` (mount and lens distortion included),
is turned by the robot's heading and cast from ``(x, y, camera_height)``. The nearest of the
hall box, the boards, the goals and the people wins; its texture is sampled with ``cv2.remap``.
Goal nets are translucent layers blended over what lies behind them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from ...atomic import write_bytes_atomic
from ...camera import CameraModel, CameraMount, rotation_zyx
from ...errors import ViscompassError
from ...io.dataset import CAMERA_NAME, DatasetEntry, write_index
from ...progress import Progress
from ..panorama.dataset import camera_info_yaml
from . import textures as tx
from .game import GameConditions, Person, apply_game_conditions, random_game_conditions
from .geometry import HallConfig, Net, along_side, field_grid, goal_geometry
from .raycast import F32, CameraRays, HitBuffer, Index, Rays, axis_plane_hit, box_hit, safe, sample

#: A view to render: file name, heading (deg), x, y (m), game conditions (none for map views).
_ViewPlan = tuple[str, float, float, float, GameConditions | None]
#: The parallax issue's recording plan: the centre and the four points halfway to the corners.
FIVE_MAP_POSITIONS = [(0.0, 0.0), (2.25, 1.5), (2.25, -1.5), (-2.25, 1.5), (-2.25, -1.5)]
#: How :func:`render_hall_dataset` turns the test views.
TEST_HEADINGS = ("fixed", "random")
#: The map recording plans of :func:`render_hall_sets`: the centre (the seed paper's) or five positions.
MAP_POSITIONS = {"centre": [(0.0, 0.0)], "five": FIVE_MAP_POSITIONS}

__all__ = [
    "FIVE_MAP_POSITIONS",
    "MAP_POSITIONS",
    "SURFACES",
    "TEST_HEADINGS",
    "GameConditions",
    "HallConfig",
    "HallSets",
    "HallScene",
    "Person",
    "field_grid",
    "random_game_conditions",
    "render_hall_dataset",
    "render_hall_sets",
]

_WRAP, _CLAMP = cv2.BORDER_WRAP, cv2.BORDER_REPLICATE
_FIELD_LEVELS = 5  # mip levels of the field texture: 1, 2, 4, 8, 16 cm
_NET_COLOUR = np.array([225.0, 228.0, 228.0], F32)
_CEILING_TILE = (11.0, 2.0)  # metres covered by one copy of the ceiling photo
_FLOOR_TEXEL = 0.02  # metres per texel of the grey floor
#: Surface classes of :meth:`HallScene.surface_labels`.
SURFACES = ("wall", "ceiling", "floor", "field", "board", "goal", "person")


class HallScene:
    """The hall: textures, the field and the fixed geometry; renders views from field positions.

    ``seed`` draws the carpet's grain, the grey floor and which photo goes on which board panel.
    """

    def __init__(self, config: HallConfig | None = None, seed: int = 0):
        self.config = c = config or HallConfig()
        rng = np.random.default_rng(seed)
        shipped = tx.load_hall_textures()
        self._panels = shipped.panels
        self._textures: list[tuple[NDArray[np.uint8], int]] = []
        self._wall = {name: self._add(shipped.walls[name], _CLAMP) for name in tx.WALL_NAMES}
        self._ceiling = self._add(shipped.ceiling, _WRAP)
        self._floor = self._add(tx.grey_floor_texture(rng), _WRAP)
        bx, by = c.board_half
        field = tx.field_texture(
            c.field_length, c.field_width, (bx, by), c.field_texel, c.line_width, c.centre_circle_diameter, rng
        )
        self._field = self._add(field, _CLAMP)
        for _ in range(1, _FIELD_LEVELS):
            field = cast(NDArray[np.uint8], cv2.pyrDown(field))
            self._add(field, _CLAMP)
        order = list(rng.permutation(len(self._panels)))
        self._boards: dict[str, int] = {}
        for name in tx.WALL_NAMES:
            count = max(1, round(2 * (by if name in ("east", "west") else bx) / c.panel_length))
            panels = [self._panels[order.pop(0)] for _ in range(count)]
            self._boards[name] = self._add(_board_strip(panels), _CLAMP)
        self._white = self._add(np.full((4, 4, 3), 238, np.uint8), _CLAMP)
        self._goals = goal_geometry(c)
        self._surface_ids = {
            "wall": list(self._wall.values()),
            "ceiling": [self._ceiling],
            "floor": [self._floor],
            "field": list(range(self._field, self._field + _FIELD_LEVELS)),
            "board": list(self._boards.values()),
            "goal": [self._white],
        }
        self._people_tex: dict[tuple, NDArray[np.uint8]] = {}
        self._rays: dict[CameraModel, CameraRays] = {}

    def _add(self, texture: NDArray[np.uint8], border: int) -> int:
        self._textures.append((texture, border))
        return len(self._textures) - 1

    # ----------------------------------------------------------------- rendering
    def render(
        self,
        camera: CameraModel,
        x: float,
        y: float,
        heading: float,
        game: GameConditions | None = None,
        rng: np.random.Generator | None = None,
    ) -> NDArray[np.uint8]:
        """BGR view of ``camera`` on a robot at (x, y) metres facing ``heading`` (rad, CCW from +x).

        ``game`` adds the game's disturbances; ``rng`` draws its sensor noise.
        """
        view, hits, textures = self._cast(camera, x, y, heading, game)
        colour = self._colour(hits, textures, game)
        transmit = np.ones(len(view.d), F32)
        for goal in self._goals:
            for net in goal.nets:
                _net_layer(view, hits, transmit, net)
        colour = colour * transmit[:, None] + _NET_COLOUR * (1.0 - transmit)[:, None]
        return apply_game_conditions(colour.reshape(camera.height, camera.width, 3), game, rng)

    def surface_labels(
        self, camera: CameraModel, x: float, y: float, heading: float, game: GameConditions | None = None
    ) -> NDArray[np.uint8]:
        """Which surface each pixel of :meth:`render` sees: an index into :data:`SURFACES`.

        The goal nets are translucent layers, not surfaces: pixels behind a net show what lies behind it.
        """
        _, hits, _ = self._cast(camera, x, y, heading, game)
        labels = np.full(len(hits.tex), SURFACES.index("person"), np.uint8)
        for name, ids in self._surface_ids.items():
            labels[np.isin(hits.tex, ids)] = SURFACES.index(name)
        return labels.reshape(camera.height, camera.width)

    def _cast(
        self, camera: CameraModel, x: float, y: float, heading: float, game: GameConditions | None
    ) -> tuple[_View, HitBuffer, list[tuple[NDArray[np.uint8], int]]]:
        """Nearest opaque surface of every pixel's ray; the textures list gains the people's."""
        c = self.config
        bx, by = c.board_half
        if not (abs(x) < bx - 0.05 and abs(y) < by - 0.05):
            raise ValueError(f"position ({x:.2f}, {y:.2f}) is outside the advertising boards (|x| < {bx}, |y| < {by})")
        cam = self._camera_rays(camera)
        view = _View(cam, cam.turned(heading), (float(x), float(y), c.camera_height), rotation_zyx(heading, 0.0, 0.0))
        hits = HitBuffer(len(view.d))
        self._hit_hall(view, hits)
        self._hit_boards(view, hits)
        for goal in self._goals:
            for lo, hi in goal.boxes:
                self._hit_box(view, hits, lo, hi)
        textures = list(self._textures)
        for person in game.people if game else ():
            self._hit_person(view, hits, person, textures)
        return view, hits, textures

    def _camera_rays(self, camera: CameraModel) -> CameraRays:
        if camera not in self._rays:
            if len(self._rays) >= 4:
                self._rays.pop(next(iter(self._rays)))
            self._rays[camera] = CameraRays.of(camera)
        return self._rays[camera]

    def _hit_hall(self, view: _View, hits: HitBuffer) -> None:
        """Walls, ceiling and floor: the exit point of the hall box (the camera is inside)."""
        c, d, o = self.config, view.d, view.origin
        half = (c.hall_length / 2, c.hall_width / 2)
        tx_ = (np.where(d.x > 0, F32(half[0]), F32(-half[0])) - F32(o[0])) / safe(d.x)
        ty_ = (np.where(d.y > 0, F32(half[1]), F32(-half[1])) - F32(o[1])) / safe(d.y)
        tz_ = (np.where(d.z > 0, F32(c.hall_height), F32(0.0)) - F32(o[2])) / safe(d.z)
        hits.t[:] = np.minimum(np.minimum(tx_, ty_), tz_)
        on_x = (tx_ <= ty_) & (tx_ <= tz_)
        on_y = ~on_x & (ty_ <= tz_)
        sides = {"east": on_x & (d.x > 0), "west": on_x & (d.x <= 0), "north": on_y & (d.y > 0)}
        sides["south"] = on_y & (d.y <= 0)
        for name, sel in sides.items():
            idx = np.flatnonzero(sel)
            px, py, pz = view.points(idx, hits.t[idx])
            s, length = along_side(name, px, py, half)
            self._set_vertical(hits, idx, self._wall[name], s / length, pz / c.hall_height)
        up = ~(on_x | on_y) & (d.z > 0)
        idx = np.flatnonzero(up)
        px, py, _ = view.points(idx, hits.t[idx])
        tex, _ = self._textures[self._ceiling]
        hits.set(idx, self._ceiling, px / _CEILING_TILE[0] * tex.shape[1], py / _CEILING_TILE[1] * tex.shape[0])
        self._hit_floor(view, hits, np.flatnonzero(~(on_x | on_y | up)))

    def _hit_floor(self, view: _View, hits: HitBuffer, idx: NDArray[np.intp]) -> None:
        """Grey floor, and the carpet inside the boards (mip level by the pixel's footprint)."""
        c = self.config
        bx, by = c.board_half
        px, py, _ = view.points(idx, hits.t[idx])
        carpet = (np.abs(px) < bx) & (np.abs(py) < by)
        hits.set(idx[~carpet], self._floor, px[~carpet] / _FLOOR_TEXEL, -py[~carpet] / _FLOOR_TEXEL)
        field, px, py = idx[carpet], px[carpet], py[carpet]
        grazing = np.sqrt(np.maximum(np.abs(view.d.z[field]), 1e-3))
        footprint = hits.t[field] * view.cam.pixel_angle[field] / grazing
        level = np.clip(np.floor(np.log2(np.maximum(footprint / c.field_texel, 1e-6)) + 0.5), 0, _FIELD_LEVELS - 1)
        scale = (1.0 / (c.field_texel * np.exp2(level))).astype(F32)
        hits.set(field, self._field, (px + bx) * scale - 0.5, (by - py) * scale - 0.5)
        hits.tex[field] += level.astype(np.int16)

    def _set_vertical(
        self, hits: HitBuffer, idx: Index, tex_id: int, s01: NDArray, z01: NDArray, texture: NDArray | None = None
    ) -> None:
        """Texel coordinates on a vertical rectangle: ``s01`` left to right, ``z01`` bottom to top."""
        h, w = (self._textures[tex_id][0] if texture is None else texture).shape[:2]
        hits.set(idx, tex_id, s01 * w - 0.5, (1.0 - z01) * h - 0.5)

    def _hit_boards(self, view: _View, hits: HitBuffer) -> None:
        """The ring of advertising boards: the exit of the ring's rectangle, when low enough."""
        c, d, o = self.config, view.d, view.origin
        bx, by = c.board_half
        tx_ = (np.where(d.x > 0, F32(bx), F32(-bx)) - F32(o[0])) / safe(d.x)
        ty_ = (np.where(d.y > 0, F32(by), F32(-by)) - F32(o[1])) / safe(d.y)
        t = np.minimum(tx_, ty_)
        z = F32(o[2]) + t * d.z
        ids, _ = hits.closer(slice(None), t, (z >= 0.0) & (z <= c.board_height))
        px, py, pz = view.points(ids, hits.t[ids])
        on_x = tx_[ids] <= ty_[ids]
        names = np.where(on_x, np.where(d.x[ids] > 0, 0, 2), np.where(d.y[ids] > 0, 1, 3))
        for k, name in enumerate(tx.WALL_NAMES):
            m = names == k
            s, length = along_side(name, px[m], py[m], (bx, by))
            self._set_vertical(hits, ids[m], self._boards[name], s / length, pz[m] / c.board_height)

    def _hit_box(self, view: _View, hits: HitBuffer, lo: tuple[float, float, float], hi: tuple[float, float, float]) -> None:
        """A white goal bar; vertical faces darker than top faces (lit from the ceiling)."""
        idx = view.window(np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]))
        t, axis, ok = box_hit(view.origin, view.d.take(idx), lo, hi)
        ids, sel = hits.closer(idx, t, ok)
        zeros = np.zeros(len(ids), F32)
        hits.set(ids, self._white, zeros, zeros, np.array([0.86, 0.78, 1.0], F32)[axis[sel]])

    def _hit_person(self, view: _View, hits: HitBuffer, person: Person, textures: list[tuple[NDArray[np.uint8], int]]) -> None:
        """A camera-facing billboard with a person's silhouette; occludes what is behind it."""
        o = view.origin
        normal = np.array([o[0] - person.x, o[1] - person.y])
        dist = float(np.hypot(*normal))
        if dist < 0.3:
            return
        nx, ny = normal / dist
        rx, ry = -ny, nx  # the viewer's right, looking along -normal
        scale = person.height / tx.PERSON_HEIGHT
        half = tx.PERSON_HALF_WIDTH * scale
        corners = [[person.x + s * half * rx, person.y + s * half * ry, z] for s in (-1, 1) for z in (0.0, person.height)]
        idx = view.window(np.array(corners))
        d = view.d.take(idx)
        denom = d.x * F32(nx) + d.y * F32(ny)
        facing = denom < -1e-6
        t = F32(dist) / np.where(facing, -denom, F32(1.0))
        px, py = F32(o[0]) + t * d.x - F32(person.x), F32(o[1]) + t * d.y - F32(person.y)
        s = (px * F32(rx) + py * F32(ry)) / F32(scale)
        z = (F32(o[2]) + t * d.z) / F32(scale)
        ids, sel = hits.closer(idx, t, facing & tx.person_mask(s, z))
        texture = self._person_texture(person)
        textures.append((texture, _CLAMP))
        s01 = (s[sel] + tx.PERSON_HALF_WIDTH) / (2 * tx.PERSON_HALF_WIDTH)
        self._set_vertical(hits, ids, len(textures) - 1, s01, z[sel] / tx.PERSON_HEIGHT, texture)

    def _person_texture(self, person: Person) -> NDArray[np.uint8]:
        key = (person.shirt, person.trousers, person.skin, person.tint)
        if key not in self._people_tex:
            if len(self._people_tex) >= 64:
                self._people_tex.clear()
            crop = self._panels[person.shirt % len(self._panels)][:, 48:112].astype(F32)
            shirt = np.clip(crop * np.asarray(person.tint, F32), 0, 255).astype(np.uint8)
            trousers = self._panels[person.trousers % len(self._panels)][:, 48:112]
            self._people_tex[key] = tx.person_texture(shirt, trousers, person.skin)
        return self._people_tex[key]

    def _colour(
        self, hits: HitBuffer, textures: list[tuple[NDArray[np.uint8], int]], game: GameConditions | None
    ) -> NDArray[np.float32]:
        """Sample every ray's texture, then apply its shade and the game's wall lighting."""
        out = np.zeros((len(hits.t), 3), F32)
        for tex_id in np.unique(hits.tex):
            idx = np.flatnonzero(hits.tex == tex_id)
            texture, border = textures[tex_id]
            out[idx] = sample(texture, hits.u[idx], hits.v[idx], border)
        shade = hits.shade
        if game is not None:
            shade = shade.copy()
            for k, name in enumerate(tx.WALL_NAMES):
                for tex_id, factor in ((self._wall[name], 1.0), (self._boards[name], 0.5)):
                    shade[hits.tex == tex_id] *= 1.0 + factor * (game.wall_light[k] - 1.0)
        return out * shade[:, None]


@dataclass(frozen=True)
class _View:
    """One render's rays: camera constants, field-frame directions, origin, heading rotation."""

    cam: CameraRays
    d: Rays
    origin: tuple[float, float, float]
    rot: NDArray[np.float64]

    def points(self, idx: Index, t: NDArray[np.float32]) -> tuple[NDArray[np.float32], ...]:
        """Components of the points at distance ``t`` along the rays ``idx``."""
        return tuple(F32(self.origin[k]) + t * self.d.component(k)[idx] for k in range(3))

    def window(self, points: NDArray[np.float64]) -> Index:
        """Pixels that may see the convex hull of ``points`` (see :meth:`CameraRays.window`)."""
        return self.cam.window(points, np.asarray(self.origin), self.rot)


def _net_layer(view: _View, hits: HitBuffer, transmit: NDArray[np.float32], net: Net) -> None:
    """Multiply the transmittance of rays crossing a net rectangle in front of their hit."""
    axis, value, (a0, a1), (b0, b1) = net
    ia, ib = [k for k in range(3) if k != axis]
    corners = np.zeros((4, 3))
    corners[:, axis] = value
    corners[:, ia] = (a0, a0, a1, a1)
    corners[:, ib] = (b0, b1, b0, b1)
    idx = view.window(corners)
    t, p = axis_plane_hit(view.origin, view.d.take(idx), axis, value)
    pa, pb = p[ia], p[ib]
    ok = (pa >= a0) & (pa <= a1) & (pb >= b0) & (pb <= b1) & (t < hits.t[idx])
    rays = (np.arange(len(hits.t))[idx] if isinstance(idx, slice) else idx)[ok]
    cover = tx.net_coverage(pa[ok], pb[ok], t[ok] * view.cam.pixel_angle[rays])
    transmit[rays] *= 1.0 - 0.9 * cover


def _board_strip(panels: list[NDArray[np.uint8]]) -> NDArray[np.uint8]:
    """Panels side by side, each with a dark frame."""
    framed = []
    for panel in panels:
        p = panel.copy()
        p[:2], p[-2:], p[:, :2], p[:, -2:] = 30, 30, 30, 30
        framed.append(p)
    return np.concatenate(framed, axis=1)


def render_hall_dataset(
    out: Path,
    camera: CameraModel,
    *,
    grid: tuple[int, int] = (10, 7),
    headings: int = 16,
    seed: int = 0,
    map_position: tuple[float, float] | list[tuple[float, float]] = (0.0, 0.0),
    on_image: Callable[[], object] | None = None,
    scene: HallScene | None = None,
    test_headings: str = "fixed",
) -> tuple[Path, Path]:
    """Write ``out/map`` (``headings`` views at ``map_position``, or at each of a list of
    positions for a multi-position map; no game conditions) and ``out/test`` (``headings``
    views at every grid position, with random game conditions). Returns both folders.

    ``test_headings``: ``fixed`` turns the test views to the map's evenly spaced headings, each
    offset by up to +-5 degrees (the seed paper's protocol, section 4); ``random`` draws each
    view's heading uniformly from [0, 360) (seeded, so reproducible).
    """
    if test_headings not in TEST_HEADINGS:
        raise ValueError(f"test headings {test_headings!r}: choose one of {', '.join(TEST_HEADINGS)}")
    out = Path(out)
    scene = scene or HallScene(seed=seed)
    rng = np.random.default_rng(seed)
    step = 360.0 / headings
    positions = [map_position] if isinstance(map_position, tuple) else list(map_position)
    map_views: list[_ViewPlan] = [
        (f"map_{k:03d}.png" if len(positions) == 1 else f"map_p{p}_{k:03d}.png", step * k, mx, my, None)
        for p, (mx, my) in enumerate(positions)
        for k in range(headings)
    ]
    test_views: list[_ViewPlan] = []
    for x, y in field_grid(grid, scene.config):
        for k in range(headings):
            jitter = rng.uniform(-5.0, 5.0)
            heading = round((rng.uniform(0.0, 360.0) if test_headings == "random" else step * k + jitter) % 360.0, 3)
            test_views.append((f"test_{len(test_views):04d}.png", heading, x, y, random_game_conditions(rng, scene.config)))
    for folder, views in (("map", map_views), ("test", test_views)):
        _write_views(out / folder, scene, camera, views, rng, on_image)
    return out / "map", out / "test"


@dataclass(frozen=True)
class HallSets:
    """The folders written, the headings per position and the number of map and test positions."""

    map_dir: Path
    test_dir: Path
    headings: int
    map_positions: int
    test_positions: int

    @property
    def map_views(self) -> int:
        return self.headings * self.map_positions

    @property
    def test_views(self) -> int:
        return self.headings * self.test_positions


def render_hall_sets(
    out: str | Path,
    *,
    grid: tuple[int, int] = (10, 7),
    headings: int = 16,
    size: tuple[int, int] = (640, 480),
    hfov_deg: float = 70.0,
    pitch_deg: float = 0.0,
    seed: int = 0,
    map_positions: str = "centre",
    test_headings: str = "random",
    progress: Progress | None = None,
) -> HallSets:
    """Write ``out/map`` and ``out/test`` (see :func:`render_hall_dataset`) with a pinhole camera of
    ``size`` and ``hfov_deg`` pitched by ``pitch_deg`` (> 0 looks down); ``map_positions`` names a
    plan of :data:`MAP_POSITIONS`."""
    if headings < 2:
        raise ViscompassError("give at least 2 headings")
    if not -89.0 <= pitch_deg <= 89.0:
        raise ViscompassError(f"pitch {pitch_deg} deg is out of range; give -89 to 89 degrees")
    if map_positions not in MAP_POSITIONS:
        raise ViscompassError(f"map positions {map_positions!r}: choose one of {', '.join(MAP_POSITIONS)}")
    if test_headings not in TEST_HEADINGS:
        raise ViscompassError(f"test headings {test_headings!r}: choose one of {', '.join(TEST_HEADINGS)}")
    camera = CameraModel.from_fov(size[0], size[1], hfov_deg, CameraMount(pitch=math.radians(pitch_deg)))
    positions = len(field_grid(grid))
    plan = MAP_POSITIONS[map_positions]
    total = headings * (len(plan) + positions)
    bar = iter(range(total)) if progress is None else iter(progress(range(total), "render", total))
    map_dir, test_dir = render_hall_dataset(
        Path(out),
        camera,
        grid=grid,
        headings=headings,
        seed=seed,
        map_position=plan,
        on_image=lambda: next(bar, None),
        test_headings=test_headings,
    )
    return HallSets(map_dir, test_dir, headings, len(plan), positions)


def _write_views(
    root: Path,
    scene: HallScene,
    camera: CameraModel,
    views: list[_ViewPlan],
    rng: np.random.Generator,
    on_image: Callable[[], object] | None,
) -> None:
    root.mkdir(parents=True, exist_ok=True)
    entries = []
    for name, heading_deg, x, y, game in views:
        image = scene.render(camera, x, y, math.radians(heading_deg), game, rng)
        ok, png = cv2.imencode(".png", image)
        if not ok:  # pragma: no cover
            raise RuntimeError(f"cannot encode {name}")
        write_bytes_atomic(root / name, png.tobytes())
        entries.append(DatasetEntry(name, root / name, heading_deg, x, y))
        if on_image:
            on_image()
    write_index(root, entries)
    write_bytes_atomic(root / CAMERA_NAME, camera_info_yaml(camera).encode())
