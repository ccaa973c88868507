"""Full 3-D structure of a multi-position map and the camera pose of a query from 2D-3D matches.

Map side (:func:`triangulate_tracks`): every landmark track (the same physical point matched
across recording positions, :mod:`viscompass.absolute.landmarks`) is intersected in 3-D from its
rays: origin = the recording camera's centre ``(x, y, z)``, direction = the feature's world
bearing and elevation (which already hold the image's heading and attitude). The point minimises
``sum_i w_i |(I - d_i d_i^T)(X - o_i)|^2``, the squared perpendicular distances to the rays,
with ``w_i = 1 / (sigma_i * range_i)^2`` (``sigma_i``: one pixel at the ray's focal
length); its covariance is the inverse of the normal matrix
(Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., section 12.2, the midpoint method
generalised to N rays).

Query side (:func:`solve_pose3d`): the camera's attitude (pitch, roll) is known (the frame's, or
the mount's), so each matched pixel gives a ray ``r_i`` in the levelled frame and the pose has
four unknowns, heading ``h`` and centre ``C``: ``r_i ~ Rz(-h) (X_i - C)``.

* Minimal solver: two points (the *upright* or gravity-aware P2P; Kukelova, Bujnak & Pajdla,
  *Closed-form solutions to minimal absolute pose problems with known vertical direction*,
  ACCV 2010). With ``X_1 - X_2 = Rz(h) (l_1 r_1 - l_2 r_2)`` the vertical component is linear in
  the depths ``l_1, l_2`` and the norm is quadratic (a rotation about z keeps both), so each
  sample has at most two solutions, in closed form; vectorised here over all samples at once.
* RANSAC (MSAC scoring, Torr & Zisserman 2000) on angular residuals, the threshold a few pixels.
* Robust refinement: Levenberg-Marquardt with a Cauchy loss (iteratively reweighted, 4 unknowns)
  of the tangent-plane residual of every inlier ray, each weighted by ``1 / sigma_i`` with
  ``sigma_i^2 = sigma_px^2 / f^2 + s_i^2 / range_i^2`` (pixel noise plus the point's own 3-D
  uncertainty seen from the camera).
* Covariance: ``(J^T J)^-1`` at the solution (Gauss-Newton), scaled by the a-posteriori variance
  factor estimated robustly (the normalised median absolute residual, squared, when above 1):
  a fit whose residuals are larger than their sigmas allow (wrong attitude, a biased map) widens
  its heading std instead of reporting a confident wrong one; a weak geometry (points in a
  narrow cone, all far away) has a large ``(J^T J)^-1`` by itself.

No library offers the gravity-aware solver inside a RANSAC from Python (OpenCV's
``solvePnPRansac`` solves 6 degrees of freedom with P3P; poselib 2.0.5 exposes ``up2p`` but not
a RANSAC over it), and with the attitude known a 6-DOF solve wastes two degrees of freedom on
what the IMU already tells: three-point samples need more inliers and fit the noise of few
matches into a wrong tilt (measured: ``docs/pose3d.md``). A frame of unknown attitude is solved
in six degrees of freedom by :mod:`viscompass.absolute.pose6d`. Angles in radians (REP 103, heading counter-clockwise from the
field's +x axis); positions in metres.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np
from numpy.typing import NDArray

from ..geometry import wrap_2pi
from .feature_map import FeatureMap

#: Pixel noise of a detected feature, in the map and in a query (px).
PIXEL_SIGMA = 1.0
#: RANSAC inlier threshold (px, converted to an angle with the focal length).
INLIER_PX = 6.0
#: Inliers a 3-D pose needs before it answers. Wrong matches are not uniform clutter (repeated
#: texture, a biased map): a handful of them can agree on a wrong pose, and with ``2k - 4``
#: degrees of freedom the median-based variance factor of a few points is itself too uncertain to
#: widen the std enough. On the shared fountain views, the poses from 8 inliers were the wrong
#: ones (5 and 8 degrees off with a 2 and 3 degree std); the planar pose or the votes answer instead.
MIN_INLIERS = 12
RANSAC_SAMPLES = 300
RANSAC_BATCH = 50
#: Scale of the Cauchy loss of the refinement, in sigmas of the normalised residuals.
CAUCHY_SCALE = 3.0
EVIDENCE_SCALE = 3.0
GEOMETRY_SCALE = math.radians(3.0)


Residuals = Callable[[NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.float64]]]


@dataclass(frozen=True)
class MapPoints:
    """3-D points of a map: ``ids`` (N,) per map feature (-1: none), ``xyz`` (P, 3) metres,
    ``sigma`` (P,) the root of the mean variance of each point (m)."""

    ids: NDArray[np.int32]
    xyz: NDArray[np.float64]
    sigma: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.xyz.shape[0])


def map_rays(fmap: FeatureMap) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Origin (camera centre, m; NaN without a position) and unit world-frame direction of every
    map feature's ray, shapes (N, 3) and (N, 3)."""
    centres = np.array([[np.nan if i.x is None else i.x, np.nan if i.y is None else i.y, i.z or 0.0] for i in fmap.images])
    b = fmap.world_bearings.astype(np.float64)
    e = fmap.elevations.astype(np.float64)
    d = np.column_stack([np.cos(e) * np.cos(b), np.cos(e) * np.sin(b), np.sin(e)])
    return centres[fmap.image_ids], d


def triangulate_tracks(fmap: FeatureMap, *, sigma: float | None = None, min_angle: float = math.radians(2.0)) -> MapPoints:
    """3-D points of the map's landmark tracks (see the module docstring).

    A track is dropped when its rays cross at less than ``min_angle`` (depth unobservable), when
    the point lies behind a ray, or when a ray misses it by more than 3 sigma after re-weighting,
    sigma scaled by the map's own ray noise when that is larger (:func:`ray_scale`).

    Parameters
    ----------
    fmap : FeatureMap
        A map with landmarks (ids per feature) and recording positions.
    sigma : float, optional
        Angular noise of one ray (rad); default :data:`PIXEL_SIGMA` over the focal length of
        the ray's camera.
    min_angle : float, optional
        Smallest accepted angle between the two most different rays of a track (rad).

    Returns
    -------
    MapPoints
        One point per usable track; empty for a map without landmarks.

    Examples
    --------
    >>> from ..camera import CameraModel
    >>> from .feature_map import LandmarkTable, MapImage
    >>> target = np.array([2.0, 1.0, 0.5])
    >>> centres = [(0.0, 0.0), (0.0, 1.0)]
    >>> d = [target - np.array([x, y, 0.0]) for x, y in centres]
    >>> fmap = FeatureMap({"name": "orb"}, np.zeros((2, 32), np.uint8),
    ...     np.array([math.atan2(v[1], v[0]) for v in d]), np.zeros(2, np.float32),
    ...     np.array([math.atan2(v[2], math.hypot(v[0], v[1])) for v in d], np.float32),
    ...     np.zeros((2, 2), np.float32), np.array([0, 1], np.int32),
    ...     [MapImage("a", 0.0, 0.0, 0.0), MapImage("b", 0.0, 0.0, 1.0)], [CameraModel.from_fov(64, 48, 90.0)],
    ...     landmarks=LandmarkTable(np.zeros(2, np.int32), np.zeros((1, 2)), np.zeros((1, 3)), np.array([2], np.int32)))
    >>> triangulate_tracks(fmap).xyz.round(6).tolist()
    [[2.0, 1.0, 0.5]]
    """
    n = len(fmap)
    table = fmap.landmarks
    if table is None or len(table) == 0:
        return MapPoints(np.full(n, -1, np.int32), np.zeros((0, 3)), np.zeros(0))
    rows = np.flatnonzero(table.ids >= 0)
    origin, direction = map_rays(fmap)
    o, d, track = origin[rows], direction[rows], table.ids[rows]
    if sigma is None:
        focal = np.array([fmap.cameras[img.camera].matrix[0] for img in fmap.images])
        ray_sigma = PIXEL_SIGMA / focal[fmap.image_ids[rows]]
    else:
        ray_sigma = np.full(rows.size, sigma)
    ok = np.all(np.isfinite(o), axis=1)
    o, d, track, rows, ray_sigma = o[ok], d[ok], track[ok], rows[ok], ray_sigma[ok]
    n_tracks = len(table)
    proj = np.eye(3)[None] - d[:, :, None] * d[:, None, :]  # (R, 3, 3): I - d d^T
    weights = np.ones(len(rows))
    xyz = np.zeros((n_tracks, 3))
    normal = np.zeros((n_tracks, 3, 3))
    for _ in range(2):
        normal = np.zeros((n_tracks, 3, 3))
        rhs = np.zeros((n_tracks, 3))
        np.add.at(normal, track, proj * weights[:, None, None])
        np.add.at(rhs, track, np.einsum("rij,rj->ri", proj, o) * weights[:, None])
        good = np.linalg.cond(normal) < 1e10
        xyz[good] = np.linalg.solve(normal[good], rhs[good][..., None])[..., 0]
        ranges = np.maximum(np.einsum("ri,ri->r", xyz[track] - o, d), 1e-3)
        weights = 1.0 / (ray_sigma * ranges) ** 2
    keep = np.linalg.cond(normal) < 1e10
    depth = np.einsum("ri,ri->r", xyz[track] - o, d)
    miss = np.linalg.norm(np.einsum("rij,rj->ri", proj, xyz[track] - o), axis=1) * np.sqrt(weights)
    scale = ray_scale(miss, track, n_tracks, keep)
    bad = np.zeros(n_tracks, bool)
    np.logical_or.at(bad, track, (depth <= 0.0) | (miss > 3.0 * scale))
    # the widest crossing angle of each track: its rays against the track's mean direction
    mean_dir = np.zeros((n_tracks, 3))
    np.add.at(mean_dir, track, d)
    mean_dir /= np.maximum(np.linalg.norm(mean_dir, axis=1, keepdims=True), 1e-12)
    spread = np.zeros(n_tracks)
    np.maximum.at(spread, track, np.arccos(np.clip(np.einsum("ri,ri->r", d, mean_dir[track]), -1.0, 1.0)))
    keep &= ~bad & (spread >= min_angle / 2.0)
    cov_trace = np.full(n_tracks, np.inf)
    cov_trace[keep] = np.trace(np.linalg.inv(normal[keep]), axis1=1, axis2=2) * scale**2
    new_index = np.full(n_tracks, -1, np.int32)
    new_index[keep] = np.arange(int(keep.sum()), dtype=np.int32)
    ids = np.full(n, -1, np.int32)
    ids[table.ids >= 0] = new_index[table.ids[table.ids >= 0]]
    return MapPoints(ids, xyz[keep], np.sqrt(cov_trace[keep] / 3.0))


def ray_scale(miss: NDArray[np.float64], track: NDArray[np.integer], n_tracks: int, usable: NDArray[np.bool_]) -> float:
    """The a-posteriori scale of the map's ray noise, robustly, never below 1.

    ``miss`` are the rays' distances from their track's point in sigmas, ``track`` each ray's
    track. Per track ``chi2 / dof`` with ``dof = 2 rays - 3``; its median over the usable
    tracks, over the median of a chi-square of one degree of freedom (0.455), is the variance
    factor (Hartley & Zisserman, section 5.1: the residual's expected size for the
    degrees of freedom left). A map recorded without its images' attitude (the mount's assumed
    for a hand-held camera tilted by a few degrees) has rays that miss their point by several
    pixels: their noise is that large, so the 3-sigma test and the points' covariances scale
    with it instead of dropping most tracks. A map whose rays fit within their pixel noise keeps 1.
    """
    counts = np.bincount(track, minlength=n_tracks)
    chi2 = np.zeros(n_tracks)
    np.add.at(chi2, track, miss**2)
    dof = 2 * counts - 3
    ok = usable & (dof >= 1)
    if not np.any(ok):
        return 1.0
    return max(1.0, math.sqrt(float(np.median(chi2[ok] / dof[ok])) / CHI2_1_MEDIAN))


#: The median of a chi-square distribution of one degree of freedom.
CHI2_1_MEDIAN = 0.4549364


@dataclass(frozen=True)
class Pose3D:
    """A camera pose (heading rad, centre m) with its 4x4 covariance ``(h, x, y, z)``."""

    heading: float
    centre: NDArray[np.float64]
    cov: NDArray[np.float64]
    inliers: NDArray[np.bool_]
    confidence: float
    #: the solved camera attitude ``(pitch, roll)`` (rad) when it was not known (a 6-DOF pose)
    attitude: tuple[float, float] | None = None
    attitude_cov: NDArray[np.float64] | None = None

    @property
    def heading_std(self) -> float:
        return math.sqrt(max(0.0, float(self.cov[0, 0])))


def _rz(h: NDArray[np.float64]) -> NDArray[np.float64]:
    c, s = np.cos(h), np.sin(h)
    z, one = np.zeros_like(h), np.ones_like(h)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, one], -1)], -2)


def upright_p2p(
    x1: NDArray[np.float64], x2: NDArray[np.float64], r1: NDArray[np.float64], r2: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Poses from two 3-D points ``x1, x2`` (K, 3) and their levelled unit rays ``r1, r2`` (K, 3).

    Returns headings (M,) and centres (M, 3) of the real solutions with positive depths (up to
    two per sample; see the module docstring).

    Examples
    --------
    >>> h, c = 0.4, np.array([1.0, -2.0, 0.3])
    >>> pts = np.array([[5.0, 1.0, 1.0], [3.0, 4.0, -0.5]])
    >>> rays = (pts - c) @ _rz(np.array(h))  # Rz(-h) (X - C), row vectors
    >>> rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    >>> hs, cs = upright_p2p(pts[:1], pts[1:], rays[:1], rays[1:])
    >>> any(abs(a - h) < 1e-9 and np.allclose(b, c) for a, b in zip(hs, cs))
    True
    """
    dd = x1 - x2
    n = np.column_stack([r2[:, 2], r1[:, 2]])  # null direction of the vertical equation
    nn = np.sum(n * n, axis=1)
    ok = nn > 1e-8
    nn = np.where(ok, nn, 1.0)
    p0 = dd[:, 2:3] * np.column_stack([r1[:, 2], -r2[:, 2]]) / nn[:, None]
    a = p0[:, :1] * r1 - p0[:, 1:] * r2
    b = n[:, :1] * r1 - n[:, 1:] * r2
    qa, qb, qc = np.sum(b * b, 1), 2 * np.sum(a * b, 1), np.sum(a * a, 1) - np.sum(dd * dd, 1)
    disc = qb * qb - 4 * qa * qc
    ok &= (disc >= 0) & (qa > 1e-12)
    root = np.sqrt(np.maximum(disc, 0.0))
    heads, centres = [], []
    for sign in (1.0, -1.0):
        t = (-qb + sign * root) / np.where(ok, 2 * qa, 1.0)
        lam = p0 + t[:, None] * n
        v = lam[:, :1] * r1 - lam[:, 1:] * r2
        h = np.arctan2(dd[:, 1], dd[:, 0]) - np.arctan2(v[:, 1], v[:, 0])
        good = ok & (lam[:, 0] > 0) & (lam[:, 1] > 0) & (np.hypot(v[:, 0], v[:, 1]) > 1e-9)
        c = x1 - lam[:, :1] * np.einsum("kij,kj->ki", _rz(h), r1)
        heads.append(h[good])
        centres.append(c[good])
    return wrap_2pi(np.concatenate(heads)), np.concatenate(centres)


def _angles(
    xyz: NDArray[np.float64], heading: NDArray[np.float64], centre: NDArray[np.float64], rays: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Angle (rad, (M, N)) between each observed levelled unit ray (N, 3) and the ray to its
    point (N, 3) from each of M poses: ``atan2(|q x r|, q . r)`` with ``q = Rz(-h) (X - C)``,
    component-wise on (M, N) arrays (the angle needs no unit ``q``)."""
    c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
    dx, dy = xyz[None, :, 0] - centre[:, 0:1], xyz[None, :, 1] - centre[:, 1:2]
    qx, qy, qz = c * dx + s * dy, c * dy - s * dx, xyz[None, :, 2] - centre[:, 2:3]
    rx, ry, rz = rays[:, 0], rays[:, 1], rays[:, 2]
    cross = np.sqrt((qy * rz - qz * ry) ** 2 + (qz * rx - qx * rz) ** 2 + (qx * ry - qy * rx) ** 2)
    return np.arctan2(cross, qx * rx + qy * ry + qz * rz)


def solve_pose3d(
    xyz: NDArray[np.float64],
    point_sigma: NDArray[np.float64],
    rays: NDArray[np.float64],
    focal_px: float,
    *,
    prior: tuple[float, float, float] | None = None,
    seed: int = 0,
) -> Pose3D | None:
    """Heading and centre of a camera from rays to known 3-D points (see the module docstring).

    Parameters
    ----------
    xyz : ndarray of float64
        Matched 3-D map points, shape (N, 3), metres (field frame, z up).
    point_sigma : ndarray of float64
        1-sigma uncertainty of each point (m), shape (N,).
    rays : ndarray of float64
        Unit rays of the matched pixels in the levelled frame (x forward, y left, z up), (N, 3).
    focal_px : float
        Focal length (px): converts the pixel noise and threshold into angles.
    prior : (float, float, float), optional
        ``(x, y, sigma)`` position prior (metres, e.g. a localisation filter's): two more
        residuals ``(x - x_p) / sigma, (y - y_p) / sigma`` in the refinement.
    seed : int, optional
        Seed of the RANSAC sampler (answers are reproducible).

    Returns
    -------
    Pose3D or None
        Heading in ``[0, 2*pi)``, centre, covariance and a confidence
        ``(1 - exp(-extra / 3)) * exp(-(heading_std / 3 deg)^2)`` (``extra``: inliers beyond the
        minimal pair); ``None`` with fewer than :data:`MIN_INLIERS` inliers.
    """
    n = len(xyz)
    if n < MIN_INLIERS:
        return None
    thr = INLIER_PX / focal_px
    best = _ransac(xyz, rays, thr, np.random.default_rng(seed))
    if best is None:
        return None
    heading0, centre0, inl = best
    sigma = np.sqrt((PIXEL_SIGMA / focal_px) ** 2 + (point_sigma / np.maximum(np.linalg.norm(xyz - centre0, axis=1), 1e-3)) ** 2)
    e1, e2 = tangent_basis(rays)

    def residuals(p: NDArray[np.float64], sel: NDArray[np.bool_]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        r, jac = _residuals(p, xyz[sel], e1[sel], e2[sel], sigma[sel])
        if prior is None:
            return r, jac
        px, py, ps = prior
        jp = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]) / ps
        return np.concatenate([r, [(p[1] - px) / ps, (p[2] - py) / ps]]), np.vstack([jac, jp])

    p0 = np.concatenate([[heading0], centre0])
    for _ in range(2):  # refine, re-classify the inliers at the refined pose, refine again if they changed
        p0 = refine(partial(residuals, sel=inl), p0)
        again = _angles(xyz, p0[:1], p0[None, 1:], rays)[0] < thr
        if int(again.sum()) < MIN_INLIERS:
            return None
        if np.array_equal(again, inl):
            break
        inl = again
    res, jac = residuals(p0, inl)
    normal = jac.T @ jac
    if np.linalg.cond(normal) > 1e12:
        return None
    cov = np.linalg.inv(normal)
    scale = 1.4826 * float(np.median(np.abs(res[: 2 * int(inl.sum())])))  # robust sigma of the normalised ray residuals
    cov *= max(1.0, scale**2)
    heading_std = math.sqrt(max(0.0, float(cov[0, 0])))
    extra = int(inl.sum()) - 2
    confidence = (1.0 - math.exp(-extra / EVIDENCE_SCALE)) * math.exp(-((heading_std / GEOMETRY_SCALE) ** 2))
    return Pose3D(float(wrap_2pi(p0[0])), p0[1:].copy(), cov, inl, float(confidence))


def _ransac(
    xyz: NDArray[np.float64], rays: NDArray[np.float64], thr: float, rng: np.random.Generator
) -> tuple[float, NDArray[np.float64], NDArray[np.bool_]] | None:
    """The MSAC-best upright P2P pose over batches of samples, stopping once enough samples were
    drawn for a 99.9 % chance of an all-inlier pair at the best inlier ratio so far (Fischler &
    Bolles 1981; at most :data:`RANSAC_SAMPLES`)."""
    n = len(xyz)
    best: tuple[float, float, NDArray[np.float64], NDArray[np.bool_]] | None = None  # cost, heading, centre, inliers
    drawn, needed = 0, RANSAC_SAMPLES
    while drawn < min(needed, RANSAC_SAMPLES):
        i = rng.integers(0, n, RANSAC_BATCH)
        j = (i + rng.integers(1, n, RANSAC_BATCH)) % n
        drawn += RANSAC_BATCH
        heads, centres = upright_p2p(xyz[i], xyz[j], rays[i], rays[j])
        if heads.size == 0:
            continue
        err = _angles(xyz, heads, centres, rays)  # (M, N)
        cost = np.sum(np.minimum(err, thr) ** 2, axis=1)  # MSAC
        k = int(np.argmin(cost))
        if best is None or cost[k] < best[0]:
            best = (float(cost[k]), float(heads[k]), centres[k], err[k] < thr)
            w = float(best[3].mean())
            needed = int(math.ceil(math.log(1e-3) / math.log(max(1e-12, 1.0 - w * w)))) if w < 1.0 else 0
    if best is None or int(best[3].sum()) < MIN_INLIERS:
        return None
    return best[1], best[2], best[3]


def _residuals(
    p: NDArray[np.float64], xyz: NDArray[np.float64], e1: NDArray[np.float64], e2: NDArray[np.float64], sigma: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Normalised tangent-plane residuals (2N,) of the pose ``p = (h, x, y, z)`` and their
    Jacobian (2N, 4): ``u = q / |q|``, ``q = Rz(-h) (X - C)``, ``du = (I - u u^T) / |q| dq``,
    so ``e^T du = g^T dq`` with ``g = (e - (e.u) u) / |q|`` (no (N, 3, 4) intermediate)."""
    c, s = math.cos(p[0]), math.sin(p[0])
    rel = xyz - p[1:]
    q = np.column_stack([c * rel[:, 0] + s * rel[:, 1], c * rel[:, 1] - s * rel[:, 0], rel[:, 2]])
    norm = np.maximum(np.sqrt(np.einsum("ij,ij->i", q, q)), 1e-12)
    u = q / norm[:, None]
    e = np.concatenate([e1, e2])  # (2N, 3): both tangent directions, stacked as the residuals
    uu, qq = np.concatenate([u, u]), np.concatenate([q, q])
    inv = 1.0 / np.tile(sigma, 2)
    eu = np.einsum("ij,ij->i", e, uu)
    g = (e - eu[:, None] * uu) * (inv / np.concatenate([norm, norm]))[:, None]
    # d q / d (h, x, y, z): (q_y, -q_x, 0), (-c, s, 0), (-s, -c, 0), (0, 0, -1)
    jac = np.column_stack(
        [g[:, 0] * qq[:, 1] - g[:, 1] * qq[:, 0], s * g[:, 1] - c * g[:, 0], -s * g[:, 0] - c * g[:, 1], -g[:, 2]]
    )
    return eu * inv, jac


def tangent_basis(rays: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two unit vectors (N, 3) each, orthogonal to each unit ray and to each other."""
    helper = np.where(np.abs(rays[:, 2:3]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    e1 = np.cross(rays, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(rays, e1)


def refine(f: Residuals, p: NDArray[np.float64], iterations: int = 8, scale: float = CAUCHY_SCALE) -> NDArray[np.float64]:
    """Levenberg-Marquardt on ``f``'s residuals with Cauchy weights ``1 / (1 + (r / scale)^2)``
    (iteratively reweighted least squares; Triggs et al., *Bundle adjustment - a modern
    synthesis*, 2000, section 6.8)."""
    lam = 1e-3
    r, jac = f(p)
    cost = float(np.sum(np.log1p((r / scale) ** 2)))
    for _ in range(iterations):
        wj = jac * (1.0 / (1.0 + (r / scale) ** 2))[:, None]
        a = wj.T @ jac
        damped = a + lam * np.diag(np.diag(a) + 1e-12)
        try:  # positive definite once damped: a direct solve, ~5x faster than least squares
            step = np.linalg.solve(damped, -(wj.T @ r))
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(damped, -(wj.T @ r), rcond=None)[0]
        q = p + step
        rq, jq = f(q)
        cq = float(np.sum(np.log1p((rq / scale) ** 2)))
        if cq < cost:
            converged = cost - cq < 1e-6 * cost or np.max(np.abs(step)) < 1e-9
            p, r, jac, cost, lam = q, rq, jq, cq, lam * 0.3
            if converged:
                break
        else:
            lam *= 10.0
    return p
