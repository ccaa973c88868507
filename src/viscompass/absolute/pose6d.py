"""The camera pose of a query whose attitude is unknown: six degrees of freedom from 2D-3D matches.

Where a frame's pitch and roll are known, :func:`viscompass.absolute.pose3d.solve_pose3d` solves
the four remaining unknowns; here the attitude is free too (a hand-held photograph, a robot
without an IMU reading). Each matched pixel gives a ray ``b_i`` in the camera *body* frame
(x forward, y left, z up) and the pose is the body-to-world rotation ``R`` and centre ``C`` with
``b_i ~ R^T (X_i - C)``.

* RANSAC: OpenCV's ``solvePnPRansac`` on the rays projected to a unit-free pinhole image
  (``f (o_x / o_z, o_y / o_z)``, ``o`` the ray in the optical frame, so the threshold is in
  pixels of the real camera): USAC with MAGSAC++ scoring (Barath et al., CVPR 2020) over
  three-point samples (P3P; Ding et al., CVPR 2023), the default, or the classic RANSAC with
  AP3P (Ke & Roumeliotis, CVPR 2017) or SQPnP (Terzakis & Lourakis, ECCV 2020) minimal samples.
  ``benchmarks/pnp_solvers.py`` measures them (``docs/pose3d.md``).
* Robust refinement: Levenberg-Marquardt with the Cauchy loss of
  :func:`viscompass.absolute.pose3d.refine` on the same tangent-plane residuals as the
  four-unknown pose (pixel noise plus each point's own uncertainty), over a rotation increment
  ``R = exp([w]_x) R_0`` and the centre (Triggs et al., *Bundle adjustment - a modern synthesis*,
  2000, section 6.8 and 9.1 for the local rotation parameters).
* Covariance: ``(J^T J)^-1`` scaled by the robust variance factor (as the four-unknown pose),
  propagated to the heading through its gradient in ``w`` (first order). The attitude is no
  longer known, so the heading std holds the tilt's uncertainty as well.

The heading is the yaw of the robot: ``R = Rz(heading + mount_yaw) Ry(pitch) Rx(roll)``
(intrinsic Z-Y'-X'', as :class:`viscompass.camera.CameraMount`; REP 103, counter-clockwise from
the field's +x axis), the solved pitch and roll are the camera's attitude (pitch > 0 looks down).
"""

from __future__ import annotations

import math
from functools import partial

import cv2
import numpy as np
from numpy.typing import NDArray

from ..camera import CameraMount, rotation_zyx
from ..geometry import wrap_2pi
from .pose3d import EVIDENCE_SCALE, GEOMETRY_SCALE, INLIER_PX, MIN_INLIERS, PIXEL_SIGMA, Pose3D, refine, tangent_basis

#: Camera body axes (x fwd, y left, z up) from optical axes (x right, y down, z fwd).
OPTICAL_TO_BODY = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
#: The RANSAC variants :func:`solve_pose6d` offers (``benchmarks/pnp_solvers.py`` measures them).
SOLVERS = ("magsac", "ap3p", "sqpnp")
RANSAC_ITERATIONS = 1000
RANSAC_CONFIDENCE = 0.999


def exp_so3(w: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrix of a rotation vector (Rodrigues' formula)."""
    return np.asarray(cv2.Rodrigues(np.asarray(w, dtype=np.float64).reshape(3, 1))[0], dtype=np.float64)


def heading_of(rotation: NDArray[np.float64], mount_yaw: float = 0.0) -> float:
    """The robot's heading of a body-to-world rotation: its Z-Y'-X'' yaw less the mount's yaw."""
    return float(math.atan2(float(rotation[1, 0]), float(rotation[0, 0])) - mount_yaw)


def ransac_pnp(
    xyz: NDArray[np.float64], rays: NDArray[np.float64], focal_px: float, solver: str = "sqpnp", seed: int = 0
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]] | None:
    """Body-to-world rotation, centre and inlier mask from OpenCV's ``solvePnPRansac``.

    ``rays`` are unit body-frame rays (N, 3); rays that do not point forward are never inliers.
    ``None`` when OpenCV finds no pose.
    """
    if solver not in SOLVERS:
        raise ValueError(f"unknown PnP solver {solver!r}; choose one of {', '.join(SOLVERS)}")
    optical = rays @ OPTICAL_TO_BODY  # b = O2B o  =>  o = O2B^T b (row vectors)
    front = optical[:, 2] > 1e-6
    if int(front.sum()) < 4:
        return None
    obj = np.ascontiguousarray(xyz[front], dtype=np.float64)
    img = np.ascontiguousarray(focal_px * optical[front, :2] / optical[front, 2:3], dtype=np.float64)
    k = np.diag([focal_px, focal_px, 1.0])
    cv2.setRNGSeed(seed)
    flags = {"magsac": cv2.USAC_MAGSAC, "ap3p": cv2.SOLVEPNP_AP3P, "sqpnp": cv2.SOLVEPNP_SQPNP}[solver]
    try:
        ok, rvec, tvec, idx = cv2.solvePnPRansac(
            obj,
            img,
            k,
            None,
            iterationsCount=RANSAC_ITERATIONS,
            reprojectionError=INLIER_PX,
            confidence=RANSAC_CONFIDENCE,
            flags=flags,
        )
    except cv2.error:  # a degenerate sample set (all points on a line, too few)
        return None
    if not ok or idx is None or len(idx) == 0:
        return None
    r_cv = exp_so3(np.asarray(rvec, dtype=np.float64).ravel())
    rotation = r_cv.T @ OPTICAL_TO_BODY.T
    centre = -r_cv.T @ tvec.ravel()
    inliers = np.zeros(len(xyz), bool)
    inliers[np.flatnonzero(front)[idx.ravel()]] = True
    return rotation, centre, inliers


def body_angles(
    xyz: NDArray[np.float64], rays: NDArray[np.float64], rotation: NDArray[np.float64], centre: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Angle (rad) between each observed body ray and the one the pose predicts, shape (N,)."""
    pred = (xyz - centre) @ rotation  # R^T (X - C), row vectors
    pred /= np.maximum(np.linalg.norm(pred, axis=1, keepdims=True), 1e-12)
    return np.arctan2(np.linalg.norm(np.cross(pred, rays), axis=1), np.sum(pred * rays, axis=1))


def solve_pose6d(
    xyz: NDArray[np.float64],
    point_sigma: NDArray[np.float64],
    rays: NDArray[np.float64],
    focal_px: float,
    *,
    mount_yaw: float = 0.0,
    prior: tuple[float, float, float] | None = None,
    solver: str = "sqpnp",
    seed: int = 0,
    found: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]] | None = None,
) -> Pose3D | None:
    """Heading, centre and attitude of a camera from rays to known 3-D points (see the module docstring).

    Parameters
    ----------
    xyz : ndarray of float64
        Matched 3-D map points, shape (N, 3), metres (field frame, z up).
    point_sigma : ndarray of float64
        1-sigma uncertainty of each point (m), shape (N,).
    rays : ndarray of float64
        Unit rays of the matched pixels in the camera body frame (x forward, y left, z up), (N, 3).
    focal_px : float
        Focal length (px): converts the pixel noise and threshold into angles.
    mount_yaw : float, optional
        The camera's yaw on the robot (rad): the heading is the robot's.
    prior : (float, float, float), optional
        ``(x, y, sigma)`` position prior (metres) adding two residuals to the refinement.
    solver : str, optional
        The RANSAC of :func:`ransac_pnp` (one of :data:`SOLVERS`).
    seed : int, optional
        Seed of OpenCV's sampler (answers are reproducible).
    found : tuple, optional
        :func:`ransac_pnp`'s answer for these inputs, when already computed (it is not run again).

    Returns
    -------
    Pose3D or None
        Heading in ``[0, 2*pi)``, centre, the 4x4 covariance of ``(heading, x, y, z)``, the
        solved ``attitude`` (pitch, roll) with its 2x2 covariance, and the confidence
        ``(1 - exp(-extra / 3)) * exp(-(heading_std / 3 deg)^2)`` (``extra``: inliers beyond the
        minimal three); ``None`` with fewer than :data:`~viscompass.absolute.pose3d.MIN_INLIERS`
        inliers.
    """
    if len(xyz) < MIN_INLIERS:
        return None
    thr = INLIER_PX / focal_px
    found = ransac_pnp(xyz, rays, focal_px, solver, seed) if found is None else found
    if found is None:
        return None
    rotation, centre, inl = found
    if int(inl.sum()) < MIN_INLIERS:
        return None
    sigma = np.sqrt((PIXEL_SIGMA / focal_px) ** 2 + (point_sigma / np.maximum(np.linalg.norm(xyz - centre, axis=1), 1e-3)) ** 2)
    e1, e2 = tangent_basis(rays)
    for _ in range(3):  # refine about the current rotation, re-classify the inliers, again if they changed
        residuals = partial(_residuals6, r0=rotation, xyz=xyz[inl], e1=e1[inl], e2=e2[inl], sigma=sigma[inl], prior=prior)
        p = refine(residuals, np.concatenate([np.zeros(3), centre]))
        rotation, centre = exp_so3(p[:3]) @ rotation, p[3:].copy()
        again = body_angles(xyz, rays, rotation, centre) < thr
        if int(again.sum()) < MIN_INLIERS:
            return None
        if np.array_equal(again, inl):
            break
        inl = again
    res, jac = _residuals6(np.concatenate([np.zeros(3), centre]), rotation, xyz[inl], e1[inl], e2[inl], sigma[inl], prior)
    full = pose_covariance(rotation, res, jac, int(inl.sum()))
    if full is None:
        return None
    cov = full[:4, :4]
    heading_std = math.sqrt(max(0.0, float(cov[0, 0])))
    extra = int(inl.sum()) - 3
    confidence = (1.0 - math.exp(-extra / EVIDENCE_SCALE)) * math.exp(-((heading_std / GEOMETRY_SCALE) ** 2))
    mount = CameraMount.from_rotation(rotation)
    return Pose3D(
        float(wrap_2pi(heading_of(rotation, mount_yaw))),
        centre,
        cov,
        inl,
        float(confidence),
        attitude=(mount.pitch, mount.roll),
        attitude_cov=full[4:, 4:],
    )


def pose_covariance(
    rotation: NDArray[np.float64], res: NDArray[np.float64], jac: NDArray[np.float64], n_inliers: int
) -> NDArray[np.float64] | None:
    """The 6x6 covariance of ``(heading, x, y, z, pitch, roll)`` from the normalised residuals
    and Jacobian of :func:`_residuals6` at ``rotation``: ``(J^T J)^-1`` scaled by the robust
    variance factor, propagated through the angles' gradients in ``w`` (first order); ``None``
    for a singular geometry."""
    normal = jac.T @ jac
    if np.linalg.cond(normal) > 1e12:
        return None
    cov6 = np.linalg.inv(normal)
    scale = 1.4826 * float(np.median(np.abs(res[: 2 * n_inliers])))  # robust sigma of the normalised ray residuals
    cov6 *= max(1.0, scale**2)
    grad = np.zeros((6, 6))  # d (heading, x, y, z, pitch, roll) / d (w, C), first order
    step = 1e-6
    for k in range(3):
        dw = np.zeros(3)
        dw[k] = step
        plus, minus = exp_so3(dw) @ rotation, exp_so3(-dw) @ rotation
        grad[0, k] = (heading_of(plus) - heading_of(minus)) / (2 * step)
        a, b = CameraMount.from_rotation(plus), CameraMount.from_rotation(minus)
        grad[4:, k] = (np.array([a.pitch, a.roll]) - np.array([b.pitch, b.roll])) / (2 * step)
    grad[1:4, 3:] = np.eye(3)
    return np.asarray(grad @ cov6 @ grad.T)


def attitude_step(
    xyz: NDArray[np.float64],
    point_sigma: NDArray[np.float64],
    rays: NDArray[np.float64],
    focal_px: float,
    level: Pose3D,
    mount: CameraMount,
    prior: tuple[float, float, float] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """The attitude change from the mount's (pitch, roll; rad) and its 2x2 covariance that the
    six-degree-of-freedom refinement would make from a gravity-aware pose ``level`` (solved
    with the mount's attitude), predicted by one Gauss-Newton step on ``level``'s inliers (plain
    least squares: they lie within the RANSAC threshold, so without the robust loss).

    The step starts where the four-unknown fit ends, so heading and centre are already at their
    optimum and the step is the tilt the residuals ask for; the covariance is that of
    :func:`solve_pose6d` (robust variance factor of the residuals after the step, predicted
    linearly). One residual evaluation instead of the 6-DOF refinements: it tells a frame
    whose attitude is the mount's without solving six unknowns. ``rays`` are body-frame
    rays (:func:`body_rays`); ``None`` for a singular geometry.
    """
    inl = level.inliers
    rotation = rotation_zyx(level.heading + mount.yaw, mount.pitch, mount.roll)
    centre = np.asarray(level.centre, dtype=np.float64)
    sigma = np.sqrt((PIXEL_SIGMA / focal_px) ** 2 + (point_sigma / np.maximum(np.linalg.norm(xyz - centre, axis=1), 1e-3)) ** 2)
    e1, e2 = tangent_basis(rays[inl])
    res, jac = _residuals6(np.concatenate([np.zeros(3), centre]), rotation, xyz[inl], e1, e2, sigma[inl], prior)
    step = np.asarray(
        np.linalg.lstsq(jac, -res, rcond=None)[0], dtype=np.float64
    )  # the inliers are within the RANSAC threshold: no robust loss
    moved = exp_so3(step[:3]) @ rotation
    full = pose_covariance(moved, res + jac @ step, jac, int(inl.sum()))
    if full is None:
        return None
    solved = CameraMount.from_rotation(moved)
    return np.array([solved.pitch - mount.pitch, solved.roll - mount.roll]), full[4:, 4:]


def _residuals6(
    p: NDArray[np.float64],
    r0: NDArray[np.float64],
    xyz: NDArray[np.float64],
    e1: NDArray[np.float64],
    e2: NDArray[np.float64],
    sigma: NDArray[np.float64],
    prior: tuple[float, float, float] | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Normalised tangent-plane residuals of ``p = (w, C)``, ``R = exp([w]_x) R_0``, and their
    Jacobian (2N (+2), 6): ``q = R^T (X - C)``, ``dq/dw = R^T [X - C]_x`` (a rotation increment
    on the left), ``dq/dC = -R^T``, ``du = (I - u u^T) / |q| dq``. With ``g = (e - (e.u) u) / |q|``
    and ``a = R g`` a row is ``e^T du = (a x (X - C), -a)``: no (N, 3, 6) intermediate."""
    rotation = exp_so3(p[:3]) @ r0
    v = xyz - p[3:]
    q = v @ rotation
    norm = np.maximum(np.sqrt(np.einsum("ij,ij->i", q, q)), 1e-12)
    u = q / norm[:, None]
    e = np.concatenate([e1, e2])  # (2N, 3): both tangent directions, stacked as the residuals
    uu, vv = np.concatenate([u, u]), np.concatenate([v, v])
    inv = 1.0 / np.tile(sigma, 2)
    eu = np.einsum("ij,ij->i", e, uu)
    g = (e - eu[:, None] * uu) * (inv / np.concatenate([norm, norm]))[:, None]
    a = g @ rotation.T
    r, jac = eu * inv, np.concatenate([np.cross(a, vv), -a], axis=1)
    if prior is None:
        return r, jac
    px, py, ps = prior
    jp = np.zeros((2, 6))
    jp[0, 3] = jp[1, 4] = 1.0 / ps
    return np.concatenate([r, [(p[3] - px) / ps, (p[4] - py) / ps]]), np.vstack([jac, jp])


def body_rays(rays: NDArray[np.float64], mount: CameraMount) -> NDArray[np.float64]:
    """Base-frame rays (N, 3) computed with ``mount`` turned back into the camera body frame."""
    return rays @ rotation_zyx(mount.yaw, mount.pitch, mount.roll)  # b = M^T r (row vectors)
