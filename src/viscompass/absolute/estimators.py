"""From matched features to a heading, a confidence and a field side.

Two estimators work on per-match angles (radians):

* :func:`seed_estimate`, exactly Baumann et al.'s (section 3.2): the circular mean of the
  matched features' *map* bearings, confidence = mean resultant length x ``1 - exp(-n/s)``
  (eq. (1)). Its answer is bounded by the camera's field of view: a match at the image edge
  votes for the bearing of the feature, not for the robot's heading.
* :func:`vote_estimate`, the default: each match votes for ``map bearing - bearing of the
  feature in the current image``, the correction of their section 5.1 (eqs. (2)-(4)), so all votes of a
  correct view agree. The votes are combined by a robust circular mode: a kernel-density peak
  on the circle, refined by a Tukey-biweight M-estimate of the mean direction. The confidence
  combines the evidence (effective inlier count) with the peak's dominance over the strongest
  competing direction: two equal peaks (a symmetric field's two goals) give ~0, not a guess.

Angles are in radians, counter-clockwise (REP 103); headings are in ``[0, 2*pi)`` from the
field's +x axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geometry import angle_diff, circular_mean, circular_std, probability_within, wrap_2pi, wrap_pi

#: Half-width of the Tukey kernel for the default estimator (rad).
DEFAULT_INLIER_WINDOW = math.radians(5.0)
#: Widest kernel half-width: how far parallax may spread one view's votes (rad).
DEFAULT_MAX_WINDOW = math.radians(20.0)
#: A rival direction must be at least this far from the answer to lower the confidence (rad).
DEFAULT_RIVAL_DISTANCE = math.radians(30.0)
#: Evidence scale (effective inliers) of the default estimator's confidence.
DEFAULT_EVIDENCE_SCALE = 6.0
#: Error floor of the default estimator's heading standard deviation (rad): camera-model
#: error, tilt and parallax make single-frame errors correlated, so they do not average away.
DEFAULT_STD_FLOOR = math.radians(1.0)
CHANCE_STD = math.pi / math.sqrt(3.0)  # the std of a direction uniform on the circle
#: Share of another scene's views whose chance matches may reach the evidence floor
#: (:func:`chance_peak`): the out-of-map budget (confidence <= 0.1 for 99% of other scenes).
#: A view past the floor gets a small raw confidence that a calibration fitted where other
#: scenes stay at 0 may lift; at 0.05, 1 in 64 rendered and 1 in 337 held-out other-scene
#: views passed it on the default demo's map, at 0.01 none of them (on the full-scale demo's
#: map 1 of its 64 rendered ones still does: real scenes' matches are not independent votes).
CHANCE_ALPHA = 0.01
_HIST_BIN = math.radians(0.5)
_N_BINS = 720


@dataclass(frozen=True)
class HeadingEstimate:
    """A heading answer.

    heading : robot heading in ``[0, 2*pi)`` rad (CCW from field +x), ``None`` for no answer.
    confidence : in ``[0, 1]``; 0 when there is no answer.
    matches : number of matches the estimate used.
    inliers : effective number of agreeing matches (Tukey weights summed; seed: ``R * n``).
    heading_std : standard deviation of the heading (rad), ``inf`` for no answer.
    p_opponent_half : probability that the heading is within 90 degrees of 0 (section 3.3's
        binary question), 0.5 when there is no answer.
    """

    heading: float | None
    confidence: float
    matches: int
    inliers: float
    heading_std: float
    p_opponent_half: float
    estimator: str

    @staticmethod
    def none(matches: int, estimator: str) -> HeadingEstimate:
        return HeadingEstimate(None, 0.0, matches, 0.0, math.inf, 0.5, estimator)


def seed_confidence(resultant_length: float, n: int, scale: float) -> float:
    """The seed compass's confidence ``R * (1 - exp(-n / s))``.

    Baumann et al., section 3.2, eq. (1): the normalised resultant length scaled down when
    few features were matched.

    Parameters
    ----------
    resultant_length : float
        Mean resultant length ``R`` of the matched bearings, in ``[0, 1]``.
    n : int
        Number of matches.
    scale : float
        The feature-count scale ``s`` (> 0).

    Returns
    -------
    float
        Confidence in ``[0, 1]``.

    Raises
    ------
    ValueError
        When ``scale`` is not positive.

    Examples
    --------
    >>> round(seed_confidence(1.0, 3, 3.0), 6)  # 1 - exp(-1)
    0.632121
    """
    if scale <= 0:
        raise ValueError("the confidence scale s must be positive")
    return float(resultant_length * (1.0 - math.exp(-n / scale)))


def seed_estimate(map_bearings: ArrayLike, *, scale: float) -> HeadingEstimate:
    """The seed compass's estimator: circular mean of the matched map bearings.

    Baumann et al., section 3.2: the matched features' directions are summed as unit vectors,
    the resultant's direction is the heading and its normalised length, scaled by eq. (1),
    the confidence.

    Parameters
    ----------
    map_bearings : array_like of float
        World bearings (rad, CCW from the field's +x axis) of the matched map features,
        flattened to shape (N,).
    scale : float
        The ``s`` of eq. (1) (> 0); the compass passes the map's mean feature count per image.

    Returns
    -------
    HeadingEstimate
        Heading in ``[0, 2*pi)``; no answer (``heading is None``) for fewer than 2 matches or
        a zero resultant.

    Raises
    ------
    ValueError
        When ``scale`` is not positive.

    Examples
    --------
    >>> e = seed_estimate(np.radians([80.0, 100.0]), scale=2.0)
    >>> round(math.degrees(e.heading), 9), round(e.confidence, 4)
    (90.0, 0.6225)
    >>> seed_estimate(np.array([0.0, math.pi]), scale=2.0).heading is None
    True
    """
    b = np.asarray(map_bearings, dtype=np.float64).ravel()
    n = int(b.size)
    if n < 2:
        return HeadingEstimate.none(n, "seed")
    mean, r = circular_mean(b)
    if mean is None:
        return HeadingEstimate.none(n, "seed")
    confidence = seed_confidence(r, n, scale)
    std = circular_std(r)
    return HeadingEstimate(
        heading=mean,
        confidence=confidence,
        matches=n,
        inliers=r * n,
        heading_std=std,
        p_opponent_half=field_side_probability(mean, std, confidence, b),
        estimator="seed",
    )


def tukey_weights(residuals: NDArray[np.floating], window: float) -> NDArray[np.float64]:
    """Tukey biweight ``(1 - (r/c)^2)^2`` for ``|r| < c``, else 0.

    Parameters
    ----------
    residuals : ndarray of float
        Angular residuals ``r`` (rad), any shape.
    window : float
        Kernel half-width ``c`` (rad, > 0).

    Returns
    -------
    ndarray of float64
        Weights in ``[0, 1]``, same shape as ``residuals``.

    Examples
    --------
    >>> tukey_weights(np.array([0.0, 0.5, 1.0]), 1.0).tolist()
    [1.0, 0.5625, 0.0]
    """
    u = np.asarray(np.divide(residuals, window, dtype=np.float64))  # a new array (0-d for a scalar), worked on in place
    w = np.subtract(1.0, np.multiply(u, u, out=u), out=u)  # 1 - (r/c)^2
    # fmax: |r| >= c (and NaN) weigh 0, the same values as where(|u| < 1, (1 - u^2)^2, 0)
    return np.square(np.fmax(w, 0.0, out=w), out=w)


def vote_density(votes: NDArray[np.float64], window: float, weights: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Kernel density of votes on the circle: a histogram convolved with the Tukey kernel.

    Parameters
    ----------
    votes : ndarray of float64
        Heading votes (rad), shape (N,); wrapped into ``[0, 2*pi)``.
    window : float
        Tukey kernel half-width (rad).
    weights : ndarray of float64, optional
        Per-vote weights, shape (N,) (default: all 1).

    Returns
    -------
    ndarray of float64
        Shape (720,): one value per 0.5 degree bin (bin ``i`` centred at ``(i + 0.5) * 0.5``
        deg), each approximating ``sum_i w_i * tukey(theta - v_i)``.

    Examples
    --------
    >>> d = vote_density(np.radians([10.0]), math.radians(5.0))
    >>> d.shape, int(np.argmax(d)), round(float(d.max()), 6)
    ((720,), 20, 1.0)
    """
    return _binned_density(_vote_bins(wrap_2pi(votes)), window, weights)


def _vote_bins(wrapped: NDArray[np.float64]) -> NDArray[np.int64]:
    """The 0.5-degree bin of each vote (:func:`vote_density`'s histogram), given wrapped into
    ``[0, 2*pi)`` (:func:`~viscompass.geometry.wrap_2pi` leaves such angles as they are)."""
    return np.floor(wrapped / _HIST_BIN).astype(np.int64) % _N_BINS


def _binned_density(bins: NDArray[np.int64], window: float, weights: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """:func:`vote_density` of votes already binned by :func:`_vote_bins` (one binning for several windows)."""
    hist = np.bincount(bins, weights=weights, minlength=_N_BINS).astype(np.float64)
    return np.fft.irfft(np.fft.rfft(hist) * _kernel_spectrum(window), n=_N_BINS)


@lru_cache(maxsize=8)
def _kernel_spectrum(window: float) -> NDArray[np.complex128]:
    offsets = np.arange(_N_BINS) * _HIST_BIN
    return np.fft.rfft(tukey_weights(angle_diff(offsets, 0.0), window))


def robust_mode(
    votes: NDArray[np.float64],
    window: float,
    *,
    iterations: int = 20,
    start: float | None = None,
    prior: NDArray[np.float64] | None = None,
    slopes: NDArray[np.float64] | None = None,
) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """Tukey M-estimate of the mean direction (a mean shift with the biweight kernel).

    Starts at ``start`` or, without one, at the peak of :func:`vote_density`. ``prior`` are
    per-vote weights (default 1).

    With ``slopes`` (``tan`` of each feature's elevation in the current image) the model is
    ``vote = heading + roll * slope``: an unknown camera roll of ``roll`` shifts the bearing of
    a feature at elevation ``e`` by about ``roll * tan(e)``, so features above and below the
    horizon disagree in opposite directions. Weighted least squares per iteration estimates
    both, with a Gaussian prior on the roll (3 degrees) whose ridge grows with the residual
    scatter, so a roll is only fitted where the votes show one. This keeps votes weighted
    towards high features unbiased.

    Parameters
    ----------
    votes : ndarray of float64
        Heading votes (rad), shape (N,).
    window : float
        Tukey kernel half-width (rad).
    iterations : int, optional
        Maximum number of re-weighting steps.
    start : float, optional
        Initial direction (rad).
    prior : ndarray of float64, optional
        Non-negative per-vote weights, shape (N,).
    slopes : ndarray of float64, optional
        ``tan`` of each feature's elevation, shape (N,).

    Returns
    -------
    mode : float
        The mode in ``[0, 2*pi)`` rad (the heading at the horizon).
    weights : ndarray of float64
        Final weight of each vote (prior x Tukey), shape (N,).
    residuals : ndarray of float64
        Residuals of the model (rad), shape (N,).

    Examples
    --------
    >>> mode, w, r = robust_mode(np.radians([10.0, 11.0, 12.0, 90.0]), math.radians(5.0))
    >>> round(math.degrees(mode), 6), w.round(4).tolist()
    (11.0, [0.9216, 1.0, 0.9216, 0.0])
    """
    if start is None:
        start = _peak(vote_density(votes, window, prior))
    mode = float(start)
    prior_w = np.ones_like(votes) if prior is None else prior
    t = np.zeros_like(votes) if slopes is None else slopes
    tt = t * t
    roll = 0.0
    offsets = angle_diff(votes, mode)  # no wrapping needed later: everything stays near the mode
    residuals = offsets
    weights = prior_w * tukey_weights(residuals, window)
    for _ in range(iterations):
        total = float(weights.sum())
        if total <= 0.0:
            break
        if slopes is None:
            shift, roll_new = float(weights @ offsets) / total, 0.0
        else:
            # ridge = (residual scale / roll prior)^2: a Gaussian prior on the roll, so noisy
            # votes (parallax) cannot pass off their scatter as a roll
            noise = float(weights @ (residuals * residuals)) / total
            swt, swtt = float(weights @ t), float(weights @ tt) + total * noise / _ROLL_PRIOR**2
            swr, swrt = float(weights @ offsets), float(weights @ (offsets * t))
            det = total * swtt - swt * swt
            if det <= 0.0:  # every vote at one elevation and no scatter: no roll to fit
                shift, roll_new = swr / total, 0.0
            else:
                shift = (swr * swtt - swt * swrt) / det
                roll_new = (total * swrt - swt * swr) / det
        step = abs(shift) + abs(roll_new - roll)
        offsets = offsets - shift
        mode += shift
        roll = roll_new
        residuals = offsets - roll * t
        weights = prior_w * tukey_weights(residuals, window)
        if step < 1e-10:
            break
    return float(wrap_2pi(mode)), weights, residuals


#: Prior standard deviation of the camera's unknown roll (rad): a walking robot sways by a
#: few degrees. The roll is a nuisance parameter; the heading is the answer.
_ROLL_PRIOR = math.radians(3.0)


def _peak(density: NDArray[np.float64]) -> float:
    return (int(np.argmax(density)) + 0.5) * _HIST_BIN


_CENTRES = (np.arange(_N_BINS) + 0.5) * _HIST_BIN


def vote_estimate(
    votes: ArrayLike,
    *,
    window: float = DEFAULT_INLIER_WINDOW,
    evidence_scale: float = DEFAULT_EVIDENCE_SCALE,
    std_floor: float = DEFAULT_STD_FLOOR,
    max_window: float = DEFAULT_MAX_WINDOW,
    rival_distance: float = DEFAULT_RIVAL_DISTANCE,
    weights: ArrayLike | None = None,
    slopes: ArrayLike | None = None,
    evidence_weights: ArrayLike | None = None,
) -> HeadingEstimate:
    """The default estimator: robust circular mode of per-match heading votes.

    1. *Which direction*: the peak of the vote density with the wide kernel ``max_window``.
       Votes of one view spread when the robot stands away from where the map was recorded
       (parallax: near landmarks shift more than far ones), so the wide kernel finds the
       cluster as a whole instead of its densest sliver.
    2. *How wide*: the cluster's robust spread (1.4826 x MAD of the votes within
       ``max_window``) sets the kernel ``w = clip(3 spread, window, max_window)``: a few
       degrees at the recording position, wide when parallax spreads the votes.
    3. *Where exactly*: a Tukey-biweight M-estimate of the mean direction with kernel ``w``.

    ``confidence = (1 - exp(-(m - max(m_alt, m_chance)) / s)) * max(0, 1 - m_alt / m)`` where
    ``m`` is the effective inlier count (the Tukey weights summed), ``m_alt`` the kernel density
    of the strongest rival direction at least ``max(2 w, rival_distance)`` away, ``m_chance``
    the density a peak of chance matches reaches (:func:`chance_peak`) and
    ``s = evidence_scale``. The first factor is Baumann et al.'s eq. (1) (section 3.2) applied
    to the inliers the mode has *beyond* its rival and beyond chance; the second is near 1 when
    one direction dominates and near 0 when two directions (e.g. both goals) are equally
    supported. Chance matches from an unknown scene pile up a few votes here and there: their
    best peak is no higher than chance allows, so the confidence stays ~0.

    ``weights`` are per-vote prior weights (the compass's elevation prior); ``slopes``, the
    ``tan`` of each feature's elevation in the current image, let step 3 model an unknown
    camera roll (:func:`robust_mode`). ``evidence_weights`` are each vote's share of one
    observation (one corner found at several pyramid levels, repeated texture matching one map
    feature): they scale the votes in ``m``, ``m_alt``, ``m_chance`` and the std, so copies do not
    pass for agreeing evidence, but not in steps 1-3. Copies of a right match are right too:
    letting the shares choose the direction cost 14 of 1120 views within 45 degrees on the
    one-position hall (and gained 3 of 1120 on the five-position one; ``benchmarks/README.md``,
    ``vote_sharing.py``).

    ``heading_std = hypot(spread_w / sqrt(m), std_floor, spread_w / 2)``: the statistical part,
    an error floor, and a systematic part that grows with the spread (parallax biases the mean
    of a view's votes by a fraction of their spread; it does not average away).

    Parameters
    ----------
    votes : array_like of float
        Per-match heading votes ``map bearing - image bearing`` (rad), flattened to (N,)
        (Baumann et al., section 5.1, the feature-offset correction).
    window : float, optional
        Narrowest Tukey half-width (rad).
    evidence_scale : float, optional
        The ``s`` of the evidence factor (effective inliers).
    std_floor : float, optional
        Error floor of ``heading_std`` (rad).
    max_window : float, optional
        Widest kernel half-width (rad), also the coarse kernel.
    rival_distance : float, optional
        Minimum distance (rad) of a rival direction from the answer.
    weights : array_like of float, optional
        Finite, non-negative per-vote prior weights, shape (N,).
    slopes : array_like of float, optional
        Finite ``tan`` of each feature's elevation, shape (N,).
    evidence_weights : array_like of float, optional
        Finite, non-negative share of one observation per vote, shape (N,); default 1.

    Returns
    -------
    HeadingEstimate
        Heading in ``[0, 2*pi)``; no answer for fewer than 2 votes or when no two votes agree
        within the kernel. When the mode's inliers ``m`` are no more than ``m_chance`` the peak is
        what matches of another scene reach: the confidence is 0 and the heading std at least
        ``CHANCE_STD`` (a direction uniform on the circle), since the heading is a guess
        (measured: on the five-position hall half of such answers are within 45 degrees; on the
        tilted views of the moving-head benchmark 14 of 15 were more than 10 degrees off, with a
        std of about 21 degrees before this floor).

    Raises
    ------
    ValueError
        When ``weights`` or ``slopes`` are not finite, not one per vote, or ``weights`` is negative.

    Examples
    --------
    >>> e = vote_estimate(np.radians([30.0, 30.5, 29.5, 30.2, 29.8, 31.0, 29.0, 30.0, 200.0]))
    >>> round(math.degrees(e.heading), 6), round(e.confidence, 3)
    (30.0, 0.409)

    Two equally supported opposite directions (a symmetric field) give no confidence:

    >>> vote_estimate(np.radians([0.0] * 4 + [180.0] * 4)).confidence
    0.0
    """
    v = wrap_2pi(np.asarray(votes, dtype=np.float64).ravel())
    n = int(v.size)
    prior = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    if prior.shape != v.shape or not _finite_non_negative(prior):
        raise ValueError("weights must be finite, non-negative and one per vote")
    share = np.ones(n) if evidence_weights is None else np.asarray(evidence_weights, dtype=np.float64).ravel()
    if share.shape != v.shape or not _finite_non_negative(share):
        raise ValueError("evidence weights must be finite, non-negative and one per vote")
    if n < 2:
        return HeadingEstimate.none(n, "default")
    bins = _vote_bins(v)
    coarse = _peak(_binned_density(bins, max_window, prior))
    residuals = angle_diff(v, coarse)
    near = residuals[(np.abs(residuals) < max_window) & (prior > 0)]
    if near.size < 2:
        return HeadingEstimate.none(n, "default")
    centre = median(near)
    spread = 1.4826 * median(np.abs(near - centre))
    w = min(max_window, max(window, 3.0 * spread))
    t = None if slopes is None else np.asarray(slopes, dtype=np.float64).ravel()
    if t is not None and (t.shape != v.shape or not np.all(np.isfinite(t))):
        raise ValueError("slopes must be finite and one per vote")
    mode, final, r = robust_mode(v, w, start=coarse + centre, prior=prior, slopes=t)
    counted = final * share  # each observation counted once
    evidence_prior = prior * share
    m = float(counted.sum())
    agreeing = int(np.sum((np.abs(r) < w) & (evidence_prior > 0)))
    m_chance = chance_peak(evidence_prior, w)
    if agreeing < 2 or m <= 0.0:  # no two votes agree within the window
        return HeadingEstimate.none(n, "default")
    density = _binned_density(bins, w, evidence_prior)
    far = np.abs(angle_diff(_CENTRES, mode)) >= max(2.0 * w, rival_distance)
    m_alt = float(density[far].max()) if np.any(far) else 0.0
    dominance = max(0.0, 1.0 - m_alt / m)
    evidence = 1.0 - math.exp(-max(0.0, m - max(m_alt, m_chance)) / evidence_scale)
    confidence = float(evidence * dominance)
    spread_w = math.sqrt(float((counted * r**2).sum()) / m)
    std = float(np.linalg.norm([spread_w / math.sqrt(m), std_floor, 0.5 * spread_w]))
    if m <= m_chance:  # a peak chance matches reach: the heading is a guess, and says so
        std = max(std, CHANCE_STD)
    return HeadingEstimate(
        heading=mode,
        confidence=confidence,
        matches=n,
        inliers=m,
        heading_std=std,
        p_opponent_half=field_side_probability(mode, std, confidence, v),
        estimator="default",
    )


def _finite_non_negative(values: NDArray[np.float64]) -> bool:
    """Whether all of ``values`` are finite and >= 0 (a NaN fails ``min >= 0``): two reductions."""
    return values.size == 0 or bool(values.min() >= 0.0 and math.isfinite(values.max()))


def median(values: NDArray[np.float64]) -> float:
    """The median of a non-empty 1-D array, with ``np.median``'s arithmetic (the mean of the two
    middle values for an even count; NaN when one is NaN) on one ``np.partition``, without the
    rest of its array machinery (a third of its cost on a frame's ~700 votes).

    Examples
    --------
    >>> median(np.array([3.0, 1.0, 2.0])), median(np.array([4.0, 1.0, 3.0, 2.0]))
    (2.0, 2.5)
    """
    n = values.size
    half = n // 2
    part = np.partition(values, (half - 1, half, n - 1) if n % 2 == 0 else (half, n - 1))
    if math.isnan(part[-1]):  # partition puts NaN last
        return math.nan
    return float(part[half]) if n % 2 else (float(part[half - 1]) + float(part[half])) / 2.0


def chance_peak(weights: NDArray[np.float64], window: float, alpha: float = CHANCE_ALPHA) -> float:
    """How many votes chance matches pile up in their best window: the evidence floor.

    Votes of matches that are not the scene's are uniform on the circle, so the number within
    ``+-window`` of one direction is Poisson with mean ``lam = n p``, ``p = window / pi``, for
    ``n = (sum w)^2 / sum(w^2)`` effective votes. The circle holds ``pi / window`` independent
    windows; the floor is the smallest count ``q`` that chance exceeds in any of them with
    probability at most ``alpha`` (Bonferroni: ``(pi / window) P(N >= q) <= alpha``), in the
    units of the weights (``q sum(w) / n``). A kernel density counts each vote at most once, so
    a peak no higher than ``q`` is no evidence of the scene.

    Parameters
    ----------
    weights : ndarray of float64
        The votes' prior weights, shape (N,).
    window : float
        Tukey kernel half-width (rad), in ``(0, pi)``.
    alpha : float, optional
        Chance (over the whole circle) that matches of another scene reach the floor.

    Returns
    -------
    float
        The floor, 0 without votes.

    Examples
    --------
    >>> chance_peak(np.ones(20), math.radians(5.0))  # lam = 0.56: 6 agreeing votes are chance
    6.0
    >>> chance_peak(np.ones(200), math.radians(5.0))  # lam = 5.6
    16.0
    """
    total = float(weights.sum())
    squares = float((weights * weights).sum())
    if total <= 0.0 or squares <= 0.0:
        return 0.0
    n = total * total / squares
    lam = n * min(1.0, window / math.pi)
    windows = max(1.0, math.pi / window)
    term = math.exp(-lam)  # P(N = k), k = 0
    tail = 1.0  # P(N >= k)
    k = 0
    while windows * tail > alpha and k < 10_000:
        tail -= term
        k += 1
        term *= lam / k
    return float(k * total / n)


def field_side_probability(heading: float, heading_std: float, confidence: float, votes: ArrayLike) -> float:
    """Probability that the robot faces the opponent half (heading within 90 deg of 0).

    The binary worker's question (Baumann et al., section 3.3: which field side, ``{0, pi}``),
    answered from the same estimate as a mixture: with probability ``confidence`` the heading
    is right and wrapped-normal with ``heading_std``, so the half follows from its mass inside
    ``(-90, 90)`` degrees; otherwise the answer falls back to the (Laplace-smoothed) share of
    votes in the opponent half, which is 0.5 when the votes split evenly, as on a symmetric field.

    Parameters
    ----------
    heading : float
        Estimated heading (rad, CCW from the field's +x axis, which points at the opponent goal).
    heading_std : float
        Its standard deviation (rad).
    confidence : float
        Confidence of the estimate, clipped to ``[0, 1]``.
    votes : array_like of float
        The votes (rad) behind the estimate, flattened to (N,).

    Returns
    -------
    float
        Probability in ``[0, 1]``.

    Examples
    --------
    >>> field_side_probability(0.0, math.radians(1.0), 1.0, [0.0])
    1.0
    >>> field_side_probability(0.0, math.radians(1.0), 0.0, [0.0, math.pi])
    0.5
    """
    v = np.asarray(votes, dtype=np.float64).ravel()
    inside = np.count_nonzero(np.abs(wrap_pi(v)) < 0.5 * math.pi)  # wrap_pi(v) is angle_diff(v, 0)
    share = (inside + 1.0) / (v.size + 2.0)
    p_model = probability_within(heading, heading_std, 0.0, 0.5 * math.pi)
    c = min(1.0, max(0.0, confidence))
    return float(c * p_model + (1.0 - c) * share)
