import math

import numpy as np
import pytest

from viscompass.absolute.estimators import (
    CHANCE_ALPHA,
    CHANCE_STD,
    field_side_probability,
    median,
    robust_mode,
    seed_confidence,
    seed_estimate,
    tukey_weights,
    vote_density,
    vote_estimate,
)


def test_seed_estimator_reproduces_the_paper_formula_on_a_hand_made_case():
    # Three matches with map bearings 0, 90 and 0 degrees; s = 4 (the map's mean feature count).
    est = seed_estimate(np.radians([0.0, 90.0, 0.0]), scale=4.0)
    # Sum of unit vectors = (2, 1): direction atan2(1, 2), length sqrt(5), normalised by n = 3.
    assert est.heading == pytest.approx(math.atan2(1.0, 2.0))
    r = math.sqrt(5.0) / 3.0
    assert est.confidence == pytest.approx(r * (1.0 - math.exp(-3.0 / 4.0)))
    assert est.matches == 3 and est.estimator == "seed"


def test_seed_confidence_eq1():
    assert seed_confidence(1.0, 0, 10.0) == 0.0
    assert seed_confidence(0.5, 10, 10.0) == pytest.approx(0.5 * (1 - math.exp(-1)))
    with pytest.raises(ValueError):
        seed_confidence(1.0, 3, 0.0)


@pytest.mark.parametrize("estimator", [seed_estimate, vote_estimate])
def test_fewer_than_two_matches_give_no_answer(estimator):
    kwargs = {"scale": 1.0} if estimator is seed_estimate else {}
    for votes in ([], [0.3]):
        est = estimator(np.array(votes), **kwargs)
        assert est.heading is None and est.confidence == 0.0 and est.p_opponent_half == 0.5


def test_seed_opposite_pair_has_no_direction():
    assert seed_estimate(np.array([0.0, math.pi]), scale=1.0).heading is None


def test_tukey_weights_exact():
    np.testing.assert_allclose(tukey_weights(np.array([0.0, 0.5, 1.0, -2.0]), 1.0), [1.0, 0.5625, 0.0, 0.0])


def test_tukey_weights_equal_the_formula_bit_for_bit():
    """The in-place evaluation gives exactly ``where(|u| < 1, (1 - u^2)^2, 0)``, edges and NaN included."""
    c = math.radians(5.0)
    edges = [0.0, -0.0, c, -c, np.nextafter(c, 0.0), np.nextafter(c, 1.0), np.nan, np.inf, -np.inf]
    r = np.concatenate([np.random.default_rng(3).normal(0.0, c, 2000), edges])
    u = r / c
    reference = np.where(np.abs(u) < 1.0, (1.0 - u * u) ** 2, 0.0)
    assert np.array_equal(tukey_weights(r, c), reference)
    assert tukey_weights(0.5, 1.0).shape == ()  # a scalar gives a 0-d array, as np.where does


@pytest.mark.parametrize("n", [1, 2, 3, 4, 699, 700])
def test_median_is_numpys(n):
    rng = np.random.default_rng(n)
    for values in (rng.normal(size=n), rng.integers(0, 3, n).astype(np.float64)):  # ties too
        assert median(values) == float(np.median(values))
    assert math.isnan(median(np.array([1.0, np.nan, 2.0][: max(n, 2)])))


def test_vote_estimate_refuses_bad_weights():
    votes = np.radians([10.0, 11.0, 12.0])
    for bad in ([1.0, -0.5, 1.0], [1.0, np.nan, 1.0], [1.0, np.inf, 1.0]):
        with pytest.raises(ValueError, match="weights"):
            vote_estimate(votes, weights=np.array(bad))
        with pytest.raises(ValueError, match="evidence weights"):
            vote_estimate(votes, evidence_weights=np.array(bad))


def test_vote_density_is_the_kernel_sum():
    """The binned FFT density equals the direct sum of Tukey kernels at the bin centres of the votes' bins."""
    votes = np.random.default_rng(4).uniform(0.0, 2 * math.pi, 50)
    w = math.radians(5.0)
    d = vote_density(votes, w)
    centres = (np.arange(720) + 0.5) * math.radians(0.5)
    binned = (np.floor(votes / math.radians(0.5)) + 0.5) * math.radians(0.5)
    direct = tukey_weights(np.angle(np.exp(1j * (centres[:, None] - binned[None, :]))), w).sum(axis=1)
    np.testing.assert_allclose(d, direct, atol=1e-9)


def test_vote_estimate_ignores_outliers_and_wraps():
    inliers = np.radians([359.0, 359.5, 0.0, 0.5, 1.0]) + 0.0
    outliers = np.radians([120.0, 200.0, 250.0])
    est = vote_estimate(np.concatenate([inliers, outliers]))
    assert abs(math.degrees(math.remainder(est.heading, 2 * math.pi))) < 1e-6  # symmetric inliers: exactly 0
    assert est.inliers == pytest.approx(float(tukey_weights(np.radians([-1.0, -0.5, 0.0, 0.5, 1.0]), math.radians(5)).sum()))
    assert est.p_opponent_half > 0.5


def test_robust_mode_converges_to_the_weighted_fixed_point():
    rng = np.random.default_rng(3)
    votes = np.concatenate([rng.normal(2.0, 0.01, 200), rng.uniform(0, 2 * math.pi, 50)])
    mode, weights, residuals = robust_mode(votes, math.radians(5.0))
    r = np.angle(np.exp(1j * (votes - mode)))
    np.testing.assert_allclose(residuals, r, atol=1e-9)
    assert float(weights @ r) == pytest.approx(0.0, abs=1e-8)  # stationary point of the M-estimate
    assert abs(mode - 2.0) < 0.005


def test_two_equal_peaks_give_near_zero_confidence():
    # A symmetric field: the same landmarks vote for 10 and 190 degrees equally.
    votes = np.radians(np.concatenate([np.full(40, 10.0), np.full(40, 190.0)]))
    est = vote_estimate(votes)
    assert est.confidence < 0.05
    assert est.p_opponent_half == pytest.approx(0.5, abs=0.05)


def test_confidence_grows_with_support_and_dominance():
    few = vote_estimate(np.radians([30.0, 30.2, 31.0]))
    many = vote_estimate(np.radians(np.full(60, 30.0)))
    contested = vote_estimate(np.radians(np.concatenate([np.full(60, 30.0), np.full(30, 150.0)])))
    assert few.confidence < many.confidence
    assert contested.confidence == pytest.approx(many.confidence * 0.5, rel=0.02)
    assert many.confidence > 0.99


def test_field_side_probability_limits():
    votes = np.radians([170.0, 175.0, 180.0])
    # confident and far from the boundary: near 0 (facing the own half)
    assert field_side_probability(math.pi, math.radians(2), 1.0, votes) == pytest.approx(0.0, abs=1e-9)
    # no confidence: Laplace-smoothed share of votes in the opponent half: (0 + 1) / (3 + 2)
    assert field_side_probability(math.pi, math.radians(2), 0.0, votes) == pytest.approx(0.2)
    # exactly on the boundary with full confidence: one half each
    assert field_side_probability(math.pi / 2, math.radians(2), 1.0, votes) == pytest.approx(0.5, abs=1e-6)


def test_prior_weights_decide_between_clusters():
    # 30 low-weight votes (near landmarks) at 100 deg, 20 full-weight votes (far) at 40 deg
    votes = np.radians(np.concatenate([np.full(30, 100.0), np.full(20, 40.0)]))
    weights = np.concatenate([np.full(30, 0.05), np.ones(20)])
    assert math.degrees(vote_estimate(votes).heading) == pytest.approx(100.0, abs=1e-6)
    est = vote_estimate(votes, weights=weights)
    assert math.degrees(est.heading) == pytest.approx(40.0, abs=1e-6)
    assert est.inliers == pytest.approx(20.0)
    with pytest.raises(ValueError, match="weights"):
        vote_estimate(votes, weights=-weights)


def test_parallax_spread_widens_the_window_and_keeps_confidence():
    # one view's votes spread evenly over +-12 deg around 50 deg (parallax), a few outliers
    rng = np.random.default_rng(2)
    votes = np.radians(np.concatenate([50.0 + rng.uniform(-12, 12, 200), rng.uniform(0, 360, 20)]))
    est = vote_estimate(votes)
    assert abs(math.degrees(est.heading) - 50.0) < 1.5  # the cluster's centre, not a sliver of it
    assert est.confidence > 0.9  # sub-peaks of one spread cluster are not rivals
    assert math.degrees(est.heading_std) > 2.0  # the spread shows in the uncertainty


def test_roll_model_removes_the_tilt_bias_of_weighted_votes():
    # A camera rolled by 3 deg: a feature at elevation e votes heading + roll * tan(e).
    rng = np.random.default_rng(4)
    elevation = np.radians(rng.uniform(-20, 30, 300))
    roll = math.radians(3.0)
    votes = math.radians(70.0) + roll * np.tan(elevation) + np.radians(rng.normal(0, 0.05, 300))
    weights = np.clip(np.degrees(elevation) / 15.0, 0.05, 1.0)  # high features count most
    biased = vote_estimate(votes, weights=weights)
    fixed = vote_estimate(votes, weights=weights, slopes=np.tan(elevation))
    assert abs(math.degrees(biased.heading) - 70.0) > 0.3
    assert abs(math.degrees(fixed.heading) - 70.0) < 0.05
    mode, _, residuals = robust_mode(votes, math.radians(5.0), prior=weights, slopes=np.tan(elevation))
    assert np.median(np.abs(residuals)) < math.radians(0.1)


def test_chance_peak_is_the_poisson_count_chance_rarely_reaches():
    from viscompass.absolute.estimators import chance_peak

    window = math.radians(5.0)
    assert chance_peak(np.zeros(0), window) == 0.0
    assert chance_peak(np.ones(20), window) == 6.0
    assert chance_peak(np.full(20, 0.5), window) == 3.0  # in the weights' units
    assert chance_peak(np.ones(20), window, alpha=0.05) == 5.0  # a looser floor
    # simulated: the highest count of uniform votes within +-5 degrees exceeds the floor rarely
    rng = np.random.default_rng(0)
    over = 0
    for _ in range(300):
        v = rng.uniform(0, 2 * math.pi, 20)
        counts = (np.abs(angle_diff_all(v)) < window).sum(axis=1)
        over += int(counts.max() > chance_peak(np.ones(20), window))
    assert over / 300 <= CHANCE_ALPHA


def angle_diff_all(v):
    d = v[:, None] - v[None, :]
    return (d + math.pi) % (2 * math.pi) - math.pi


def test_votes_of_chance_matches_give_no_confidence():
    rng = np.random.default_rng(4)
    estimates = [vote_estimate(rng.uniform(0, 2 * math.pi, int(rng.integers(5, 80)))) for _ in range(200)]
    assert np.mean(np.array([e.confidence for e in estimates]) <= 0.1) >= 0.99
    # a peak no higher than chance matches reach is a guess, and its std says so (the tilted
    # views of benchmarks/moving_head.py answered with a 21-degree std were mostly > 10 degrees off)
    assert np.mean([e.heading is None or e.heading_std >= CHANCE_STD for e in estimates]) >= 0.95
    # ... but still an answer: on the five-position hall half of such guesses are within 45 degrees
    assert sum(e.heading is not None and e.heading_std >= CHANCE_STD and e.confidence == 0.0 for e in estimates) >= 20
    strong = vote_estimate(np.r_[np.radians(30.0 + rng.normal(0, 0.5, 40)), rng.uniform(0, 2 * math.pi, 40)])
    assert strong.confidence > 0.9


def test_evidence_weights_count_observations_without_choosing_the_direction():
    """12 votes at 30 degrees that are 4 observations (each found 3 times) against 6 single
    votes at 200: the direction is the one most votes agree on, the confidence is what the
    observations support (4 against a rival of 6: none), and the std counts 4, not 12."""
    rng = np.random.default_rng(3)
    votes = np.radians(np.r_[30.0 + rng.normal(0, 0.5, 12), 200.0 + rng.normal(0, 0.5, 6)])
    share = np.r_[np.full(12, 1.0 / 3.0), np.ones(6)]
    est = vote_estimate(votes, evidence_weights=share)
    assert abs(math.degrees(est.heading) - 30.0) < 0.5
    assert est.confidence == 0.0
    assert est.inliers == pytest.approx(4.0, abs=0.3)
    counted_all = vote_estimate(votes)
    assert counted_all.heading == pytest.approx(est.heading) and counted_all.confidence > 0.1
    assert counted_all.heading_std < est.heading_std
    with pytest.raises(ValueError):
        vote_estimate(votes, evidence_weights=-share)
    with pytest.raises(ValueError):
        vote_estimate(votes, evidence_weights=share[:-1])
