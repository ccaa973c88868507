"""The filter on hand-made streams with exact expectations."""

import math

import numpy as np
import pytest

from viscompass.fusion import FilterSettings, HeadingFilter

DEG = math.pi / 180


def err_deg(a: float, b: float) -> float:
    return abs(math.degrees((a - b + math.pi) % (2 * math.pi) - math.pi))


def test_a_constant_rate_is_integrated_exactly():
    f = HeadingFilter(FilterSettings(gyro_noise_density=0.0, bias_prior_std=1e-6, kidnap_rate=0.0), heading=1.0, std=0.5 * DEG)
    for k in range(1001):  # 10 s at 100 Hz, 10 deg/s
        f.gyro(k * 0.01, 10 * DEG)
    b = f.belief(10.0)
    assert err_deg(b.heading, 1.0 + 100 * DEG) < 0.02
    assert math.degrees(b.std) == pytest.approx(0.5, abs=0.05)  # no smearing by the grid
    assert b.flip_probability < 1e-6


def test_gyro_bias_is_estimated_from_fixes():
    rng = np.random.default_rng(0)
    f = HeadingFilter()
    truth, bias = 0.3, 0.1 * DEG  # 6 deg/min
    for k in range(1, 6001):
        t = k / 100
        truth += 5 * DEG * 0.01
        f.gyro(t, 5 * DEG + bias + rng.normal(0, 0.2 * DEG))
        if k % 20 == 0:
            f.fix(t, truth + rng.normal(0, 2 * DEG), 0.9, 2 * DEG)
    b = f.belief()
    assert math.degrees(b.bias) == pytest.approx(0.1, abs=0.01)
    assert err_deg(b.heading, truth) < 1.0


def test_a_confident_burst_of_mirrored_fixes_is_rejected_but_raises_the_flip_probability():
    f = HeadingFilter()
    heading, t = 0.5, 0.0
    for _ in range(50):  # 10 s of good fixes, standing still
        t += 0.2
        f.gyro(t, 0.0)
        f.fix(t, heading, 0.9, 2 * DEG)
    flips = []
    for _ in range(5):  # 1 s of confident fixes pointing at the other goal
        t += 0.2
        f.gyro(t, 0.0)
        f.fix(t, heading + math.pi, 0.95, 2 * DEG)
        b = f.belief()
        assert err_deg(b.heading, heading) < 2.0
        flips.append(b.flip_probability)
    assert flips[-1] > flips[0] and max(flips) < 0.5
    for _ in range(10):
        t += 0.2
        f.gyro(t, 0.0)
        f.fix(t, heading, 0.9, 2 * DEG)
    assert f.belief().flip_probability < 0.01


def test_a_guess_is_no_evidence_for_its_heading_or_its_mirror():
    """A fix with a chance-level std (104 deg, confidence 0: the compass's guess) is skipped: the
    belief after good fixes and guesses is that after the good fixes alone, and from an unknown
    heading a guess does not make its mirror image the mode."""

    def run(guess: bool) -> HeadingFilter:
        f = HeadingFilter()
        t = 0.0
        for k in range(31):  # ends with a good fix
            for _ in range(40):
                f.gyro(t, 20 * DEG)
                t += 0.005
            truth = 1.0 + 20 * DEG * t
            if k % 2 == 0:
                f.fix(t, truth, 0.9, 0.5 * DEG)
            elif guess:  # guesses within 45 degrees would otherwise enter the noise estimate
                f.fix(t, truth + (k % 7 - 3) * 12 * DEG, 0.0, 104 * DEG)
            else:  # only the time passes
                f.propagate(t)
        return f

    with_guesses, without = run(True), run(False)
    assert np.array_equal(with_guesses.p, without.p)
    f = HeadingFilter()
    f.fix(0.0, 1.0, 0.0, 104 * DEG)
    assert float(np.ptp(f.p, axis=1).max()) == 0.0  # every heading still as likely


def test_a_guess_with_a_confidence_points_to_its_heading_not_its_mirror_nor_its_noise():
    """A guess the calibration gives some confidence (0.2, std 104 deg) is a chance direction
    when wrong: from an unknown heading it favours its own heading, and guesses 30 degrees off
    do not widen the fixes' noise estimate, so good fixes 2 degrees away still move the heading."""
    f = HeadingFilter()
    f.fix(0.0, 1.0, 0.2, 104 * DEG)
    assert err_deg(f.belief(0.0).heading, 1.0) < 1.0
    f, t = HeadingFilter(), 0.0
    for k in range(60):  # 20 good fixes, 30 guesses, 10 good fixes 2 degrees away
        for _ in range(40):
            f.gyro(t, 20 * DEG)
            t += 0.005
        truth = 20 * DEG * t
        if k < 20:
            f.fix(t, truth, 0.9, 0.5 * DEG)
        elif k < 50:
            f.fix(t, truth + (30 if k % 2 else -30) * DEG, 0.2, 104 * DEG)
        else:
            f.fix(t, truth + 2 * DEG, 0.9, 0.5 * DEG)
    assert err_deg(f.belief(t).heading, truth + 2 * DEG) < 0.5


def test_after_a_fall_both_halves_stay_alive_until_the_evidence_decides():
    f = HeadingFilter(heading=0.0, std=DEG)
    f.kidnap(1.0)
    after = f.belief(1.0)
    assert after.flip_probability > 0.3  # honest: no half is known
    # a symmetric view: doubtful fixes, half of them mirrored
    t = 1.0
    for k in range(10):
        t += 0.2
        f.fix(t, 2.0 + (math.pi if k % 2 else 0.0), 0.3, 3 * DEG)
    doubtful = f.belief(t)
    assert 0.3 < doubtful.flip_probability < 0.7
    assert min(err_deg(doubtful.heading, 2.0), err_deg(doubtful.heading, 2.0 + math.pi)) < 2.0
    for _ in range(15):  # then 3 s of clear views of the true goal (one view: counted as new once per 2 s)
        t += 0.2
        f.fix(t, 2.0, 0.9, 2 * DEG)
    decided = f.belief(t)
    assert err_deg(decided.heading, 2.0) < 1.0 and decided.flip_probability < 0.05


def test_an_unsignalled_kidnap_is_recovered_from_by_the_kidnap_rate():
    """Slower than a signalled fall: the new heading has only the kidnap rate's prior mass."""
    f = HeadingFilter()
    t = 0.0
    for _ in range(25):
        t += 0.2
        f.fix(t, 1.0, 0.9, 2 * DEG)
    turned_at = t
    while err_deg(f.belief().heading, 2.5) > 2.0:
        t += 0.2
        f.fix(t, 2.5, 0.9, 2 * DEG)
        assert t - turned_at < 5.0  # standing still: one view, new evidence only as time passes
    assert f.belief().flip_probability < 0.5


def test_relative_increments_drive_the_heading_without_a_gyro():
    f = HeadingFilter(heading=0.0, std=DEG)
    for k in range(1, 11):
        f.relative(k * 0.1, 3 * DEG, 0.1 * DEG)
    b = f.belief()
    assert err_deg(b.heading, 30 * DEG) < 0.05 and math.degrees(b.std) == pytest.approx(
        math.hypot(1.0, 0.1 * math.sqrt(10)), abs=0.05
    )


def test_relative_increments_observe_the_gyro_bias():
    f = HeadingFilter(heading=0.0, std=DEG)
    bias = 0.2 * DEG
    f.reset_relative()
    for k in range(1, 3001):  # 30 s, the gyro reads rate + bias; the relative compass sees the true turn
        t = k / 100
        f.gyro(t, 2 * DEG + bias)
        if k % 10 == 0:
            f.relative(t, 2 * DEG * 0.1, 0.05 * DEG)
    b = f.belief()
    assert math.degrees(b.bias) == pytest.approx(0.2, abs=0.02)
    assert err_deg(b.heading, 60 * DEG) < 1.0


def test_out_of_order_measurements_are_refused():
    f = HeadingFilter()
    f.gyro(1.0, 0.0)
    with pytest.raises(ValueError, match="time order"):
        f.gyro(0.5, 0.0)


def test_fixes_alone_follow_a_turning_robot():
    """No gyro, no relative yaw: the heading may wander, and fixes are not tempered."""
    f = HeadingFilter()
    t = 0.0
    for _ in range(40):  # 8 s at 5 Hz, turning at 10 deg/s
        t += 0.2
        f.fix(t, 0.5 + 10 * DEG * t, 0.9, 2 * DEG)
    b = f.belief()
    assert err_deg(b.heading, 0.5 + 10 * DEG * t) < 2.0 and b.flip_probability < 0.05


def test_relative_turning_makes_fixes_new_evidence():
    """With relative yaw and no gyro, turning between fixes counts like the gyro's turning."""
    f = HeadingFilter()
    f.reset_relative(0.0)
    t, heading = 0.0, 1.0
    for _ in range(10):
        for _ in range(6):  # 30 deg/s between fixes
            t += 0.2 / 6
            heading += 1 * DEG
            f.relative(t, 1 * DEG, 0.05 * DEG)
        assert math.degrees(f._turned) == pytest.approx(6.0)
        f.fix(t, heading, 0.9, 2 * DEG)
    assert err_deg(f.belief().heading, heading) < 1.0


def test_rotate_turns_the_belief_for_the_second_half():
    f = HeadingFilter(heading=0.3, std=DEG)
    f.rotate(math.pi)
    assert err_deg(f.belief(0.0).heading, 0.3 + math.pi) < 0.01


def test_non_finite_inputs_are_refused_not_silently_resetting_the_belief():
    from viscompass.fusion import OnlineFusion

    f = HeadingFilter(heading=30 * DEG, std=2 * DEG)
    for bad in ({"heading": math.nan, "confidence": 0.8}, {"heading": 0.5, "confidence": math.nan}):
        with pytest.raises(ValueError, match="non-finite"):
            f.fix(1.0, **bad)
    with pytest.raises(ValueError, match="non-finite"):
        f.gyro(1.0, math.inf)
    online = OnlineFusion()
    online.fix(0.0, 30 * DEG, 0.9, 2 * DEG)
    before = online.fix(0.1, 30 * DEG, 0.9, 2 * DEG)
    after = online.fix(0.2, 0.7, math.nan, 2 * DEG)  # a NaN confidence: no answer, the belief stays
    assert before is not None and after is not None
    assert err_deg(after.heading, 30 * DEG) < 1.0 and after.flip_probability < 0.05


def test_gyro_samples_at_once_equal_one_by_one():
    rng = np.random.default_rng(3)
    times = np.cumsum(rng.uniform(0.004, 0.006, 400))
    rates = rng.normal(0.2, 0.05, 400)
    small = FilterSettings(bins=90)
    one, many = HeadingFilter(small, t0=0.0, heading=1.0, std=DEG), HeadingFilter(small, t0=0.0, heading=1.0, std=DEG)
    for k in range(0, 400, 7):  # a fix every 7 samples, as at 200 Hz IMU / 30 Hz camera
        for t, r in zip(times[k : k + 7], rates[k : k + 7]):
            one.gyro(t, r)
        many.gyro_samples(times[k : k + 7], rates[k : k + 7])
        fix_t = times[min(k + 7, 399)]
        one.fix(fix_t, 1.0 + 0.2 * fix_t, 0.8, 2 * DEG)
        many.fix(fix_t, 1.0 + 0.2 * fix_t, 0.8, 2 * DEG)
    np.testing.assert_allclose(many.p, one.p, rtol=1e-9, atol=1e-15)
    with pytest.raises(ValueError, match="time order"):
        many.gyro_samples(np.array([0.0]), np.array([0.0]))
    with pytest.raises(ValueError, match="non-finite"):
        many.gyro_samples(np.array([times[-1] + 1]), np.array([math.nan]))


def test_the_bias_walk_accumulates_over_short_steps():
    """Per frame the walk is ~1e-4 bins^2; summed over a minute it must show (a sampled kernel rounded it away)."""
    s = FilterSettings(bins=90, bias_prior_std=0.05 * DEG, bias_walk=0.02 * DEG, kidnap_rate=0.0)
    f = HeadingFilter(s, heading=0.0, std=DEG)
    before = f.belief().bias_std
    for k in range(1, 601):  # 60 s of gyro samples at 10 Hz, each propagated as a frame would (0.016 bins^2 each)
        f.gyro(k / 10, 0.0)
        f.propagate(k / 10)
    after = f.belief().bias_std
    assert math.degrees(math.sqrt(after**2 - before**2)) == pytest.approx(0.02 * math.sqrt(60), rel=0.1)


def test_a_gyro_step_turns_each_bias_row_by_its_own_rotation_and_mixes_in_the_kidnap_share():
    s = FilterSettings(bias_bins=5, bias_range=0.5, bias_prior_std=1.0, kidnap_rate=0.01)
    f = HeadingFilter(s, t0=0.0, heading=1.0, std=0.1)
    before = f.p.copy()
    f.gyro(0.0, 0.3)
    f.propagate(2.0)  # 0.6 rad of gyro, bias row i turns by 0.6 - 2 biases[i]
    k = np.arange(s.bins // 2 + 1)
    shifts = 0.6 - 2.0 * f.biases
    blur = np.exp(-0.5 * s.gyro_noise_density**2 * 2.0 * k**2)
    spectrum = np.fft.rfft(before, axis=1) * np.exp(-1j * np.outer(shifts, k)) * blur
    expected = np.clip(np.fft.irfft(spectrum, n=s.bins, axis=1), 0.0, None)
    expected /= expected.sum()
    expected = (1 - 0.02) * expected + 0.02 * expected.sum(axis=1, keepdims=True) / s.bins
    np.testing.assert_allclose(f.p, expected, rtol=0, atol=1e-12)
    means = np.angle(f.p @ np.exp(1j * f.headings))
    np.testing.assert_allclose(means, np.angle(np.exp(1j * (1.0 + shifts))), atol=1e-6)


def test_the_float_angle_difference_is_the_array_ones_bit_for_bit():
    from viscompass.fusion.heading_filter import _angle_diff
    from viscompass.geometry import angle_diff

    rng = np.random.default_rng(5)
    values = [*rng.uniform(-20, 20, 400), 0.0, math.pi, -math.pi, 2 * math.pi, 1e-17, -1e-17, 3 * math.pi]
    for a, b in zip(values, values[::-1]):
        assert _angle_diff(a, b) == float(angle_diff(a, b))
