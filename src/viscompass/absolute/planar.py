"""Planar bearing geometry: triangulating landmarks and solving the robot's pose from bearings.

The field is a plane; a landmark is a 2-D point ``L`` (field frame, metres) and an
observation is a bearing: from position ``P`` with heading ``h`` a landmark is seen at
``b = atan2(L - P) - h`` (robot frame, counter-clockwise).

* :func:`triangulate` intersects world-frame rays from known positions (map building).
* :func:`resect` is a linear solver for the pose from >= 3 bearings to known landmarks: in
  the rotated unknowns ``z = (cos h, sin h, u, v)`` with ``(u, v) = R(-h) P`` every bearing
  gives one *linear* homogeneous equation, so three determine ``z`` up to scale (the null
  space), and more give a least-squares answer (a planar analogue of the DLT; Hartley &
  Zisserman, *Multiple View Geometry*, 2nd ed., section 4.1).
* :func:`resect_two` is the minimal solver with a position prior: two bearings fix the
  inscribed angle at the robot, so it lies on a circle through both landmarks (the inscribed
  angle theorem); the point of that circle nearest the prior is taken.
* :func:`refine_pose` is Gauss-Newton on the angular residuals, weighted by each landmark's
  uncertainty, with an optional Gaussian position prior; it returns the pose covariance.
* :func:`ransac_pose` draws minimal sets (3 landmarks, or 2 with a position prior),
  scores them by angular inliers and refines the best.

Degenerate configurations (coincident or collinear-with-the-robot landmarks, parallel rays)
raise :class:`DegenerateGeometry` or return ``None`` instead of a confident wrong answer.

Angles are in radians, counter-clockwise (REP 103); headings are in ``[0, 2*pi)`` from the
field's +x axis; positions are in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geometry import angle_diff, wrap_2pi


class DegenerateGeometry(ValueError):
    """The configuration does not determine the unknowns (e.g. parallel rays)."""


@dataclass(frozen=True)
class Landmark:
    """A triangulated point: position (m), its 2x2 covariance (m^2), and rays used."""

    xy: NDArray[np.float64]
    cov: NDArray[np.float64]
    rays: int


def triangulate(
    origins: ArrayLike, bearings: ArrayLike, *, sigma: float = math.radians(0.5), min_angle: float = math.radians(3.0)
) -> Landmark:
    """Least-squares intersection of rays ``origin_i + t (cos b_i, sin b_i)``, ``t > 0``.

    Each ray's perpendicular distance is weighted by ``1 / (sigma * range_i)^2`` (a bearing error
    ``sigma`` moves the point sideways by ``range * sigma``), re-weighted once at the first
    estimate.

    Parameters
    ----------
    origins : array_like of float
        Ray origins (field frame, metres), reshaped to (N, 2), N >= 2.
    bearings : array_like of float
        World bearings of the rays (rad, CCW from the field's +x axis), shape (N,).
    sigma : float, optional
        Bearing standard deviation (rad).
    min_angle : float, optional
        Smallest crossing angle (rad) of the best pair of rays.

    Returns
    -------
    Landmark
        The point (m), its 2x2 covariance (m^2) and the number of rays.

    Raises
    ------
    DegenerateGeometry
        For fewer than two rays, when no two rays cross at ``min_angle`` or more (all parallel
        or antiparallel: the depth is then unknown), or when the intersection lies behind a ray.

    Examples
    --------
    >>> lm = triangulate([[0.0, 0.0], [2.0, 0.0]], [math.pi / 4, 3 * math.pi / 4])
    >>> lm.xy.round(9).tolist(), lm.rays
    ([1.0, 1.0], 2)
    """
    p = np.asarray(origins, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(bearings, dtype=np.float64).ravel()
    if p.shape[0] != b.size or b.size < 2:
        raise DegenerateGeometry("triangulation needs at least two rays")
    d = np.column_stack([np.cos(b), np.sin(b)])
    crossing = float(np.max(np.abs(np.sin(angle_diff(b[:, None], b[None, :])))))
    if crossing < math.sin(min_angle):
        raise DegenerateGeometry("the rays are (anti)parallel: the landmark's distance is unknown")
    n = np.column_stack([-d[:, 1], d[:, 0]])  # normals
    weights = np.ones(b.size)
    for _ in range(2):
        a = (n * weights[:, None]).T @ n
        rhs = (n * weights[:, None]).T @ np.sum(n * p, axis=1)
        if not np.all(np.isfinite(a)) or np.linalg.cond(a) > 1e8:
            raise DegenerateGeometry("the rays do not intersect in one point")
        xy = _solve(a, rhs)
        ranges = np.sum((xy - p) * d, axis=1)
        if np.any(ranges <= 0.0):
            raise DegenerateGeometry("the intersection lies behind a ray")
        weights = 1.0 / (sigma * ranges) ** 2
    cov = _inverse((n * weights[:, None]).T @ n)
    return Landmark(xy=xy, cov=cov, rays=int(b.size))


@dataclass(frozen=True)
class Pose:
    """A planar pose with its 3x3 covariance (x, y in m; heading in rad)."""

    x: float
    y: float
    heading: float
    cov: NDArray[np.float64]
    inliers: NDArray[np.bool_]

    @property
    def heading_std(self) -> float:
        return math.sqrt(max(0.0, float(self.cov[2, 2])))

    @property
    def position_sigma(self) -> float:
        """Root of the mean of the position variances (m)."""
        return math.sqrt(max(0.0, float(self.cov[0, 0] + self.cov[1, 1]) / 2.0))


def predicted_bearings(landmarks: NDArray[np.float64], x: float, y: float, heading: float) -> NDArray[np.float64]:
    """Robot-frame bearings ``atan2(L - P) - h`` of landmarks seen from a pose.

    Parameters
    ----------
    landmarks : ndarray of float64
        Landmark positions (field frame, metres), shape (N, 2).
    x, y : float
        Robot position (metres).
    heading : float
        Robot heading (rad).

    Returns
    -------
    ndarray of float64
        Shape (N,), bearings in ``[-pi, pi)`` rad, counter-clockwise from the robot's +x axis.

    Examples
    --------
    >>> predicted_bearings(np.array([[1.0, 0.0], [0.0, 1.0]]), 0.0, 0.0, math.pi / 2).round(9).tolist()
    [-1.570796327, 0.0]
    """
    dx, dy = landmarks[:, 0] - x, landmarks[:, 1] - y
    return np.asarray(angle_diff(np.arctan2(dy, dx), heading))


def resect(landmarks: ArrayLike, bearings: ArrayLike, max_condition: float = 1e6) -> tuple[float, float, float]:
    """Pose from >= 3 bearings to known landmarks (linear, see the module docstring).

    Parameters
    ----------
    landmarks : array_like of float
        Landmark positions (field frame, metres), reshaped to (N, 2), N >= 3.
    bearings : array_like of float
        Robot-frame bearings to them (rad), shape (N,).
    max_condition : float, optional
        Largest accepted ratio of the first to the second-smallest singular value.

    Returns
    -------
    (float, float, float)
        ``x``, ``y`` (metres) and heading in ``[0, 2*pi)`` rad.

    Raises
    ------
    DegenerateGeometry
        When the null space is not one-dimensional (e.g. all landmarks and the robot on one
        line, or on one circle) or the solution puts landmarks behind the camera.

    Examples
    --------
    >>> lm = np.array([[3.0, 0.0], [0.0, 3.0], [-3.0, 0.0], [1.0, -2.0]])
    >>> b = predicted_bearings(lm, 0.5, 0.25, 0.3)
    >>> [round(v, 9) for v in resect(lm, b)]
    [0.5, 0.25, 0.3]
    """
    lm = np.asarray(landmarks, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(bearings, dtype=np.float64).ravel()
    if lm.shape[0] != b.size or b.size < 3:
        raise DegenerateGeometry("resection needs at least three landmarks")
    centre = lm.mean(axis=0)
    scale = max(float(np.abs(lm - centre).max()), 1e-9)
    q = (lm - centre) / scale  # conditioning (Hartley's normalisation)
    cb, sb = np.cos(b), np.sin(b)
    # cross(u(b), R(-h) q - (u, v)) = 0, linear in z = (c, s, u, v)
    a = np.column_stack([cb * q[:, 1] - sb * q[:, 0], -cb * q[:, 0] - sb * q[:, 1], sb, -cb])
    if not np.all(np.isfinite(a)):
        raise DegenerateGeometry("the landmarks or bearings are not finite")
    try:
        _, sv, vt = np.linalg.svd(a)
    except np.linalg.LinAlgError:
        raise DegenerateGeometry("the landmarks do not determine the pose (no SVD)") from None
    if b.size == 3:
        sv = np.r_[sv, 0.0]
    if sv[-2] < 1e-12 or (sv[-2] / max(sv[0], 1e-300)) < 1.0 / max_condition:
        raise DegenerateGeometry("the landmarks do not determine the pose (degenerate configuration)")
    z = vt[-1]
    norm = math.hypot(z[0], z[1])
    if norm < 1e-12:
        raise DegenerateGeometry("the landmarks do not determine the heading")
    z = z / norm
    for sign in (1.0, -1.0):  # the lines do not know their direction: keep the one looking forward
        c, s, u, v = sign * z
        px, py = c * u - s * v, s * u + c * v  # P = R(h) (u, v)
        heading = math.atan2(s, c)
        forward = np.cos(np.arctan2(q[:, 1] - py, q[:, 0] - px) - heading - b)
        if np.all(forward > 0.0):
            return float(px * scale + centre[0]), float(py * scale + centre[1]), float(wrap_2pi(heading))
    raise DegenerateGeometry("no pose sees every landmark in front of the camera")


def resect_two(landmarks: ArrayLike, bearings: ArrayLike, near: tuple[float, float]) -> tuple[float, float, float]:
    """Pose ``(x, y, heading)`` seeing two landmarks at ``bearings``, nearest to ``near``.

    The robot sees the chord ``L1 L2`` under the angle ``b2 - b1``, so it lies on one of the two
    circles through both landmarks with that inscribed angle; the candidate nearest ``near``
    that reproduces both bearings exactly is returned.

    Parameters
    ----------
    landmarks : array_like of float
        Two landmark positions (metres), shape (2, 2).
    bearings : array_like of float
        Robot-frame bearings to them (rad), shape (2,).
    near : (float, float)
        Position prior ``(x, y)`` (metres).

    Returns
    -------
    (float, float, float)
        ``x``, ``y`` (metres) and heading in ``[0, 2*pi)`` rad.

    Raises
    ------
    DegenerateGeometry
        For coincident landmarks, (anti)parallel bearings, or when no point of the right arc
        is near.

    Examples
    --------
    >>> lm = np.array([[3.0, 0.0], [0.0, 3.0]])
    >>> b = predicted_bearings(lm, 0.5, 0.25, 0.3)
    >>> [round(v, 9) for v in resect_two(lm, b, near=(0.5, 0.25))]
    [0.5, 0.25, 0.3]
    """
    lm = np.asarray(landmarks, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(bearings, dtype=np.float64).ravel()
    if lm.shape[0] != 2 or b.size != 2:
        raise DegenerateGeometry("the two-bearing solver takes exactly two landmarks")
    chord = lm[1] - lm[0]
    c = float(np.hypot(*chord))
    alpha = abs(float(angle_diff(b[1], b[0])))
    if c < 1e-9 or alpha < 1e-6 or math.pi - alpha < 1e-6:
        raise DegenerateGeometry("two coincident landmarks or (anti)parallel bearings do not fix a circle")
    radius = c / (2.0 * math.sin(alpha))
    normal = np.array([-chord[1], chord[0]]) / c
    mid = 0.5 * (lm[0] + lm[1])
    q = np.asarray(near, dtype=np.float64)
    best: tuple[float, tuple[float, float, float]] | None = None
    for side in (1.0, -1.0):
        centre = mid + side * (c / (2.0 * math.tan(alpha))) * normal
        r = q - centre
        dist = float(np.hypot(*r))
        point = centre + radius * (r / dist if dist > 1e-12 else normal)
        seen = np.arctan2(lm[:, 1] - point[1], lm[:, 0] - point[0])
        hs = seen - b
        heading = math.atan2(float(np.sin(hs).sum()), float(np.cos(hs).sum()))
        if float(np.max(np.abs(angle_diff(hs, heading)))) > 1e-6:
            continue  # the projection fell on the arc that sees the chord under pi - alpha
        gap = float(np.hypot(*(point - q)))
        if best is None or gap < best[0]:
            best = (gap, (float(point[0]), float(point[1]), float(wrap_2pi(heading))))
    if best is None:
        raise DegenerateGeometry("no point of the circle near the prior sees both bearings")
    return best[1]


def refine_pose(
    landmarks: ArrayLike,
    bearings: ArrayLike,
    start: tuple[float, float, float],
    sigmas: ArrayLike,
    *,
    prior: tuple[float, float, float] | None = None,
    iterations: int = 15,
) -> tuple[tuple[float, float, float], NDArray[np.float64]]:
    """Gauss-Newton on angular residuals; returns the pose and its covariance.

    Parameters
    ----------
    landmarks : array_like of float
        Landmark positions (metres), reshaped to (N, 2).
    bearings : array_like of float
        Robot-frame bearings to them (rad), shape (N,).
    start : (float, float, float)
        Initial ``(x, y, heading)`` (metres, metres, rad).
    sigmas : array_like of float
        Per-bearing standard deviations (rad), shape (N,), e.g. the bearing noise combined
        with the landmark's position uncertainty seen from the robot.
    prior : (float, float, float), optional
        ``(x, y, sigma)`` of a Gaussian position prior (metres).
    iterations : int, optional
        Maximum number of Gauss-Newton steps.

    Returns
    -------
    pose : (float, float, float)
        ``x``, ``y`` (metres) and heading in ``[0, 2*pi)`` rad.
    cov : ndarray of float64
        Shape (3, 3), covariance of ``(x, y, heading)`` (m^2, m rad, rad^2).

    Raises
    ------
    DegenerateGeometry
        For a singular normal matrix.

    Examples
    --------
    >>> lm = np.array([[3.0, 0.0], [0.0, 3.0], [-3.0, 0.0], [1.0, -2.0]])
    >>> b = predicted_bearings(lm, 0.5, 0.25, 0.3)
    >>> pose, cov = refine_pose(lm, b, (0.6, 0.2, 0.25), np.full(4, 0.01))
    >>> [round(v, 9) for v in pose], cov.shape
    ([0.5, 0.25, 0.3], (3, 3))
    """
    lm = np.asarray(landmarks, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(bearings, dtype=np.float64).ravel()
    w = 1.0 / np.asarray(sigmas, dtype=np.float64).ravel() ** 2
    x, y, h = start
    for _ in range(iterations):
        dx, dy = lm[:, 0] - x, lm[:, 1] - y
        r2 = dx * dx + dy * dy
        res = np.asarray(angle_diff(np.arctan2(dy, dx) - h, b))
        jac = np.column_stack([dy / r2, -dx / r2, -np.ones_like(b)])  # d residual / d (x, y, h)
        normal = (jac * w[:, None]).T @ jac
        grad = (jac * w[:, None]).T @ res
        if prior is not None:
            px, py, ps = prior
            normal[:2, :2] += np.eye(2) / ps**2
            grad[:2] += np.array([x - px, y - py]) / ps**2
        if not np.all(np.isfinite(normal)) or np.linalg.cond(normal) > 1e12:
            raise DegenerateGeometry("the pose is not determined by these bearings")
        step = _solve(normal, grad)
        x, y, h = x - step[0], y - step[1], h - step[2]
        if float(np.abs(step).max()) < 1e-12:
            break
    return (float(x), float(y), float(wrap_2pi(h))), _inverse(normal)


def _solve(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a^-1 b``; a singular or non-finite system is :class:`DegenerateGeometry`."""
    try:
        x = np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        raise DegenerateGeometry("singular system: the geometry does not determine the unknowns") from None
    if not np.all(np.isfinite(x)):
        raise DegenerateGeometry("the geometry gives no finite solution")
    return np.asarray(x, dtype=np.float64)


def _inverse(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a^-1`` (a covariance); a singular or non-finite matrix is :class:`DegenerateGeometry`."""
    return _solve(a, np.eye(a.shape[0]))


def _ransac_trials(inlier_ratio: float, sample: int, confidence: float = 0.999) -> int:
    """Trials for ``confidence`` of drawing one all-inlier sample (Fischler & Bolles 1981)."""
    good = inlier_ratio**sample
    if good >= 1.0 - 1e-12:
        return 1
    if good <= 1e-12:
        return 1_000_000
    return int(math.ceil(math.log(1.0 - confidence) / math.log(1.0 - good)))


def ransac_pose(
    landmarks: ArrayLike,
    bearings: ArrayLike,
    sigmas: ArrayLike,
    *,
    threshold: float = math.radians(2.0),
    prior: tuple[float, float, float] | None = None,
    iterations: int = 200,
    rng: np.random.Generator | None = None,
) -> Pose | None:
    """Robust pose from bearings to landmarks (RANSAC over minimal sets, then refinement).

    Stops early once the best inlier ratio makes an all-inlier sample 99.9% likely to have
    been drawn (adaptive RANSAC, Fischler & Bolles 1981), after at most ``iterations`` trials.

    Parameters
    ----------
    landmarks : array_like of float
        Landmark positions (metres), reshaped to (N, 2).
    bearings : array_like of float
        Robot-frame bearings to them (rad), shape (N,).
    sigmas : array_like of float
        Per-bearing standard deviations (rad), shape (N,).
    threshold : float, optional
        Inlier threshold on the angular residual (rad).
    prior : (float, float, float), optional
        ``(x, y, sigma)`` position prior (metres); minimal sets are then pairs.
    iterations : int, optional
        Maximum number of trials.
    rng : numpy.random.Generator, optional
        Sampler (default: seeded with 0, so results are reproducible).

    Returns
    -------
    Pose or None
        The refined pose with its covariance and inlier mask; ``None`` when no minimal set
        explains >= 3 bearings (>= 2 with a prior) within ``threshold``, or the geometry is
        degenerate.

    Examples
    --------
    >>> lm = np.array([[3.0, 0.0], [0.0, 3.0], [-3.0, 0.0], [1.0, -2.0], [-1.0, -3.0]])
    >>> b = predicted_bearings(lm, 0.5, 0.25, 0.3)
    >>> b[3] += 0.5  # one wrong match
    >>> pose = ransac_pose(lm, b, np.full(5, 0.01))
    >>> round(pose.x, 6), round(pose.y, 6), round(pose.heading, 6), pose.inliers.tolist()
    (0.5, 0.25, 0.3, [True, True, True, False, True])
    """
    lm = np.asarray(landmarks, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(bearings, dtype=np.float64).ravel()
    sig = np.asarray(sigmas, dtype=np.float64).ravel()
    n = b.size
    minimal = 2 if prior is not None else 3
    if n < minimal:
        return None
    rng = rng or np.random.default_rng(0)
    best: tuple[int, float, tuple[float, float, float]] | None = None
    needed = iterations
    trial = 0
    while trial < min(iterations, needed):
        trial += 1
        pick = rng.choice(n, size=minimal, replace=False)
        try:
            if prior is None:
                pose = resect(lm[pick], b[pick])
            else:  # the point nearest the prior that sees both bearings
                pose = resect_two(lm[pick], b[pick], (prior[0], prior[1]))
        except DegenerateGeometry:
            continue
        res = np.abs(predicted_bearings(lm, *pose) - b)
        res = np.minimum(res, 2 * math.pi - res)
        count = int(np.sum(res < threshold))
        cost = float(np.sum(np.minimum(res, threshold) ** 2))
        if best is None or count > best[0] or (count == best[0] and cost < best[1]):
            best = (count, cost, pose)
            needed = _ransac_trials(count / n, minimal)
    if best is None:
        return None
    pose = best[2]
    inliers = np.zeros(n, dtype=bool)
    for _ in range(3):  # refine on the inliers, then re-select them at the refined pose
        res = np.abs(np.asarray(angle_diff(predicted_bearings(lm, *pose), b)))
        inliers = res < threshold
        if inliers.sum() < minimal:
            return None
        try:
            pose, cov = refine_pose(lm[inliers], b[inliers], pose, sig[inliers], prior=prior)
        except DegenerateGeometry:
            return None
    return Pose(pose[0], pose[1], pose[2], cov, inliers)
