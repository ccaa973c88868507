"""A Bayes filter for heading on the circle, with gyro bias: absolute fixes + relative motion.

The belief is a density on a grid of headings x gyro biases (720 x 41 cells by default): exact
Bayes on the circle, multimodal by construction, so after a fall both goals can stay alive until
the evidence decides -- what a single Kalman mode cannot represent. It unites the two systems'
fusion rules: the RoboCup compass filtered with odometry (Baumann et al., section 3.3, a
complementary filter) and the UAV compass combined its relative yaw with an external reference
(Liu et al. 2022, section 3.1.2 step 8).

* **Prediction** (gyro z rate, or relative yaw increments from the relative compass or odometry):
  every bias row is shifted by its own rotation ``integral(rate) - bias * T`` and blurred by the
  gyro's angle random walk -- both in the Fourier domain, where a shift is a phase ramp and a
  Gaussian blur a product, so neither smears the grid. The bias rows diffuse by the bias random
  walk. An unsignalled jump (a kidnap) has a small rate: that share of the belief becomes uniform.
* **Absolute fix** (heading, confidence, std): multiplied by :func:`.likelihood.fix_likelihood`,
  whose outlier components reject confident-but-wrong fixes without a threshold. The fix's std
  is at least the robust spread of the recent fixes about the filter's mode (an innovation-based
  noise estimate): a compass whose reported std is too small -- bearings biased by parallax --
  would otherwise look like one that points exactly at the mirrored heading.
* **Relative increments with a gyro**: the gyro drives the heading and the increments observe the
  bias (each bias row's predicted rotation against the measured one).
* **A guess** (a fix whose std is 90 degrees or more, as the compass gives a chance-level answer):
  when wrong, a chance direction rather than the mirror image, and no sample of the noise; with
  confidence 0 it is no evidence and is skipped.
* **Fall or kidnap** (:meth:`HeadingFilter.kidnap`): the heading becomes uniform, the bias is kept.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geometry import MAD_TO_SIGMA, TWO_PI, angle_diff, wrap_2pi
from .likelihood import fix_likelihood, wrapped_normal

#: The bias random walk is applied to the grid once it amounts to this many bins^2 (see ``_diffuse_bias``).
BIAS_DIFFUSION_STEP = 0.05


@dataclass(frozen=True)
class FilterSettings:
    """Noise models and grid. Angles in rad, rates in rad/s, times in s.

    ``gyro_noise_density``: angle random walk, rad/s/sqrt(Hz). ``bias_walk``: rad/s/sqrt(s).
    ``kidnap_rate``: unsignalled heading jumps per second. ``correlation_time`` and
    ``correlation_turn``: how long, and over how much turning, compass errors stay correlated
    (see :mod:`.likelihood`): a robot that stands facing one confusing view gets the same wrong
    answer again and again, and only a new view is new evidence. A relative increment whose source
    gives no std gets ``sqrt((relative_scale_error * increment)^2 + relative_drift^2 * dt)``: a
    keyframe tracker's error grows with the rotation it measures and slowly with time, not per
    frame (its frame-to-frame increments are not independent). With neither a gyro nor relative
    yaw, the heading follows a random walk of ``heading_walk`` (a robot may turn at any time) and
    fixes are not tempered: without a motion input the filter cannot tell a new view from the same
    one, and tempering would make it lag a turning robot.
    """

    bins: int = 720
    bias_bins: int = 41
    bias_range: float = math.radians(1.0)
    bias_prior_std: float = math.radians(0.3)
    gyro_noise_density: float = math.radians(0.02)
    bias_walk: float = math.radians(0.002)
    kidnap_rate: float = 1.0 / 600.0
    correlation_time: float = 2.0
    correlation_turn: float = math.radians(15.0)
    max_confidence: float = 0.9
    flip_share: float = 0.5
    min_fix_std: float = math.radians(1.0)
    #: a fix whose std is at least this is a guess (see :meth:`HeadingFilter.fix`)
    guess_std: float = math.radians(90.0)
    innovation_window: int = 30  # recent fix residuals for the empirical fix std
    heading_walk: float = math.radians(10.0)  # rad/sqrt(s): how the heading may wander with no motion input
    relative_drift: float = math.radians(0.05)  # rad/sqrt(s)
    relative_scale_error: float = 0.005
    #: s: a relative stream silent for longer (tracker lost, file ended) is no motion input any more:
    #: the heading walks and fixes are not tempered, as without one
    relative_timeout: float = 0.5


@dataclass(frozen=True)
class HeadingBelief:
    """The filter's answer at time ``t``.

    ``heading`` (rad, [0, 2 pi)) and ``std`` describe the dominant mode (without the uniform
    floor of the kidnap model); ``flip_probability`` is the belief mass more than 90 degrees
    from it (the other half); ``yaw_variance`` is the second moment of the whole belief about
    ``heading`` (rad^2), about ``std^2 + flip_probability * pi^2`` -- the honest variance for a
    Gaussian consumer such as a ROS covariance (``viscompass.ros.pose.fused_pose_fields``). ``bias`` and ``bias_std``
    estimate the gyro's z bias (rad/s).
    """

    t: float
    heading: float
    std: float
    flip_probability: float
    yaw_variance: float
    bias: float
    bias_std: float


class HeadingFilter:
    """Feed timestamped measurements in time order; :meth:`belief` at any time after the last one.

    Examples
    --------
    >>> f = HeadingFilter(t0=0.0, heading=1.0, std=0.05)
    >>> f.gyro(0.0, 0.1)  # 0.1 rad/s counter-clockwise, held
    >>> round(f.belief(1.0).heading, 6)  # one second later
    1.1
    """

    def __init__(
        self, settings: FilterSettings = FilterSettings(), t0: float = 0.0, heading: float | None = None, std: float = 0.0
    ):
        s = self.settings = settings
        self.headings = np.arange(s.bins) * (2.0 * math.pi / s.bins)
        self.biases = np.linspace(-s.bias_range, s.bias_range, s.bias_bins)
        self._k = np.arange(s.bins // 2 + 1, dtype=np.float64)  # Fourier mode = cycles per turn
        self._mode_blur = np.exp(-0.5 * (self._k * math.radians(3.0)) ** 2)  # the 3-degree blur that finds the mode
        bias_prior = np.exp(-0.5 * (self.biases / max(s.bias_prior_std, 1e-9)) ** 2)
        if heading is None:
            heading_prior = np.full(s.bins, 1.0 / s.bins)
        else:
            heading_prior = wrapped_normal(self.headings - heading, max(std, 2 * math.pi / s.bins))
        self.p = np.outer(bias_prior, heading_prior)
        self.p /= self.p.sum()
        self.t = float(t0)
        self._rate: float | None = None  # last gyro rate (zero-order hold)
        self._gyro_angle = 0.0  # integral of the raw rate since the last propagation
        self._gyro_time = 0.0
        self._uses_gyro = False
        self._uses_relative = False
        self._relative_gyro = (0.0, 0.0)  # raw gyro integral and time since the last relative sample
        self._last_fix_t: float | None = None
        self._turned = 0.0  # |gyro rotation| since the last fix (rad)
        self._residuals: collections.deque[float] = collections.deque(maxlen=settings.innovation_window)
        self._last_relative_t: float | None = None
        self._bias_variance = 0.0  # bias random walk not applied yet, (rad/s)^2

    # ------------------------------------------------------------------ motion
    def gyro(self, t: float, rate: float) -> None:
        """A gyro z sample (rad/s, counter-clockwise) at time ``t``; held until the next one."""
        _require_finite(t=t, rate=rate)
        self._advance_gyro(t)
        self._rate = float(rate)
        self._uses_gyro = True

    def gyro_samples(self, times: ArrayLike, rates: ArrayLike) -> None:
        """Gyro z samples in time order (s, rad/s), as many calls of :meth:`gyro` in one: each
        rate held until the next sample, ``integral = sum(rate_i dt_i)``.

        A loop over Python floats: a frame's few samples (~7 at 200 Hz IMU and 30 Hz camera)
        cost a tenth of the ~20 array operations that would do the same.

        Raises ``ValueError`` for a non-finite value or samples out of time order, before any
        is taken in.
        """
        t = np.asarray(times, dtype=np.float64).reshape(-1).tolist()
        r = np.asarray(rates, dtype=np.float64).reshape(-1).tolist()
        if len(t) != len(r):
            raise ValueError(f"{len(t)} gyro times but {len(r)} rates")
        if not t:
            return
        if not (all(map(math.isfinite, t)) and all(map(math.isfinite, r))):
            raise ValueError("non-finite time or rate given to the heading filter")
        if t[0] < self.time - 1e-9 or any(b < a - 1e-9 for a, b in zip(t, t[1:])):
            raise ValueError(f"gyro samples from t={t[0]} are not in time order after the filter time {self.time}")
        self._advance_gyro(t[0])  # the held rate up to the first sample
        if len(t) > 1:
            angle = turned = span = 0.0
            for start, stop, rate in zip(t, t[1:], r):
                dt = stop - start
                if dt > 0:
                    angle += rate * dt
                    turned += abs(rate) * dt
                    span += dt
            self._gyro_angle += angle
            self._turned += turned
            a, T = self._relative_gyro
            self._relative_gyro = (a + angle, T + span)
            self._gyro_time = max(t[-1] - self.t, self._gyro_time)  # the last stamp exactly, as gyro() keeps it
        self._rate = r[-1]
        self._uses_gyro = True

    def _advance_gyro(self, t: float) -> None:
        dt = t - self.t - self._gyro_time
        if dt < -1e-9:
            raise ValueError(f"measurement at t={t} is older than the filter time {self.t + self._gyro_time}; feed in time order")
        if dt > 0 and self._rate is not None:
            self._gyro_angle += self._rate * dt
            self._turned += abs(self._rate) * dt
            a, T = self._relative_gyro
            self._relative_gyro = (a + self._rate * dt, T + dt)
        if dt > 0:
            self._gyro_time += dt

    def propagate(self, t: float) -> None:
        """Move the belief to time ``t`` with the gyro integrated since the last propagation."""
        self._advance_gyro(t)
        T = self._gyro_time
        if T <= 0:
            return
        if self._uses_gyro:  # bias row i turns by gyro_angle - biases[i] T; the kidnap share in the same step
            share = min(self.settings.kidnap_rate * T, 1.0)
            self._shift(self._gyro_angle, self.settings.gyro_noise_density**2 * T, slope=T, keep=1.0 - share)
            self._bias_variance += self.settings.bias_walk**2 * T
            self._diffuse_bias()
        else:  # no motion input over (part of) the interval: the heading may have wandered
            unseen = T - self._relative_cover(self.t, self.t + T)
            if unseen > 0:
                self._shift(0.0, self.settings.heading_walk**2 * unseen)
            self._kidnap_mix(self.settings.kidnap_rate * T)
        self.t += T
        self._gyro_angle = 0.0
        self._gyro_time = 0.0

    def _relative_cover(self, start: float, stop: float) -> float:
        """How much of ``[start, stop]`` a live relative stream covers (s): up to
        ``relative_timeout`` after its last sample (all of it before a first timed sample)."""
        if not self._uses_relative:
            return 0.0
        if self._last_relative_t is None:
            return stop - start
        live_until = self._last_relative_t + self.settings.relative_timeout
        return max(0.0, min(stop, live_until) - start)

    def _relative_live(self, t: float) -> bool:
        """Whether a relative stream is a motion input at ``t`` (a sample within ``relative_timeout``)."""
        if not self._uses_relative:
            return False
        return self._last_relative_t is None or t <= self._last_relative_t + self.settings.relative_timeout

    def relative(self, t: float, increment: float, std: float | None = None) -> None:
        """A yaw increment (rad) since the previous relative sample (relative compass, odometry)."""
        _require_finite(t=t, increment=increment)
        self._uses_relative = True
        self.propagate(t)
        if std is None or not std > 0:
            dt = 0.0 if self._last_relative_t is None else max(t - self._last_relative_t, 0.0)
            std = math.hypot(self.settings.relative_scale_error * increment, self.settings.relative_drift * math.sqrt(dt))
            std = max(std, 1e-4)
        self._last_relative_t = t
        if self._uses_gyro:
            a, T = self._relative_gyro
            predicted = a - self.biases * T
            var = std**2 + self.settings.gyro_noise_density**2 * T
            self.p *= np.exp(-0.5 * (predicted - increment) ** 2 / var)[:, None]
            self._normalise()
        else:
            self._shift(increment, std**2)
            self._turned += abs(increment)
        self._relative_gyro = (0.0, 0.0)

    def reset_relative(self, t: float | None = None) -> None:
        """Start a new relative interval at ``t`` (the first sample of a relative stream)."""
        self._uses_relative = True
        self._relative_gyro = (0.0, 0.0)
        self._last_relative_t = t

    @property
    def time(self) -> float:
        """The time up to which measurements have been taken in (s)."""
        return self.t + self._gyro_time

    def rotate(self, angle: float) -> None:
        """Turn the whole belief by ``angle`` (rad), e.g. pi when the teams change sides."""
        self._shift(float(angle), 0.0)
        self._residuals.clear()

    def kidnap(self, t: float) -> None:
        """A fall or a kidnap at ``t``: the heading is unknown from now on; the bias is kept."""
        self.propagate(t)
        self._kidnap_mix(1.0)
        self._last_fix_t = None

    # ------------------------------------------------------------------ absolute fixes
    def fix(self, t: float, heading: float, confidence: float, std: float | None = None) -> None:
        """An absolute compass fix: heading (rad), confidence in [0, 1], its std (rad).

        A fix whose std is at least ``guess_std`` (90 degrees) says its heading is a guess: the
        absolute compass gives an answer whose vote peak is no higher than chance matches reach a
        std of at least 104 degrees, that of a direction uniform on the circle
        (``viscompass.absolute.estimators.CHANCE_STD``). A wrong guess is a chance direction,
        not the mirror image, so the outlier model's mirror share is 0 for it, and its residual
        is no sample of the compass's noise. A guess with confidence 0 is then no evidence at
        all: it is skipped, and leaves the next fix's tempering as it was.
        """
        _require_finite(t=t, heading=heading, confidence=confidence)
        self.propagate(t)
        s = self.settings
        guess = std is not None and std >= s.guess_std
        if guess and not confidence > 0:
            return
        if self._last_fix_t is None or not (self._uses_gyro or self._relative_live(t)):
            kappa = 1.0
        else:  # a fix is new evidence in proportion to the time and the turning since the last one
            kappa = min(1.0, (t - self._last_fix_t) / s.correlation_time + self._turned / s.correlation_turn)
        sigma = max(std if std is not None and std > 0 else s.min_fix_std, s.min_fix_std, self._empirical_std())
        if not guess:
            self._note_residual(heading)
        flip_share = 0.0 if guess else s.flip_share
        likelihood = fix_likelihood(
            self.headings, heading, sigma, confidence, flip_share=flip_share, max_confidence=s.max_confidence, kappa=kappa
        )
        self.p *= likelihood[None, :]
        self._normalise()
        self._last_fix_t = t
        self._turned = 0.0

    def _note_residual(self, heading: float) -> None:
        """Remember how far a fix lies from the belief's mode (same half only: a mirrored fix is no noise sample)."""
        marginal = self.p.sum(axis=0)
        mode = float(self.headings[int(np.argmax(marginal))])
        if float(marginal.max()) * marginal.size < 20.0:  # no clear mode yet (e.g. after a fall)
            return
        residual = abs(_angle_diff(heading, mode))
        if residual < math.pi / 4:
            self._residuals.append(residual)

    def _empirical_std(self) -> float:
        """1.4826 x the median absolute residual of the recent fixes (0 with fewer than 5)."""
        n = len(self._residuals)
        if n < 5:
            return 0.0
        ordered = sorted(self._residuals)  # np.median's arithmetic, without its array machinery (30 values)
        median = ordered[n // 2] if n % 2 else (ordered[n // 2 - 1] + ordered[n // 2]) / 2
        return MAD_TO_SIGMA * median

    # ------------------------------------------------------------------ output
    def belief(self, t: float | None = None) -> HeadingBelief:
        """The belief at ``t``, propagated there first; without ``t``, at the last propagation
        (gyro samples taken in since then are not applied yet)."""
        if t is not None:
            self.propagate(t)
        marginal = self.p.sum(axis=0)
        smooth = np.fft.irfft(np.fft.rfft(marginal) * self._mode_blur, n=marginal.size)
        mode = self.headings[int(np.argmax(smooth))]
        # the mode's moments without the uniform floor that the kidnap model keeps everywhere
        peak = marginal - float(marginal.min())
        heading, std, _ = _half_circle_moments(self.headings, peak, mode)
        heading, std, _ = _half_circle_moments(self.headings, peak, heading)  # re-centred on the mean
        delta = angle_diff(self.headings, heading)
        flip = float(marginal[np.abs(delta) >= math.pi / 2].sum())
        variance = float(marginal @ delta**2)  # second moment of the whole belief about the heading
        bias_marginal = self.p.sum(axis=1)
        bias = float(bias_marginal @ self.biases)
        spread = max(bias_marginal @ (self.biases - bias) ** 2, 0.0)
        bias_std = float(np.sqrt(spread + self._bias_variance))  # with the walk not applied to the grid yet
        return HeadingBelief(self.t, heading, std, flip, variance, bias, bias_std)

    # ------------------------------------------------------------------ internals
    def _shift(self, offset: float, variance: float, slope: float = 0.0, keep: float = 1.0) -> None:
        """Shift bias row ``i`` by ``offset - slope * biases[i]`` (rad), blur every row by
        ``variance`` (rad^2) and keep ``keep`` of each row's shape, the rest becoming uniform (the
        kidnap model): ``P_i(k) *= exp(-1j k shift_i) exp(-variance k^2 / 2)``, and ``* keep`` for
        ``k > 0``, on the rows' spectra.

        The shifts are linear in the row (the bias grid is evenly spaced), so the table of phase
        ramps is ``first(k) * ratio(k)^i``: two exponentials of the modes and a product row by
        row -- no (bias x modes) table of exponentials, and no table at all when every row turns
        alike (``slope`` 0). The error after ``i`` products is ~``i`` ulp.
        """
        spectrum = np.fft.rfft(self.p, axis=1)
        k = self._k
        lowest = float(self.biases[0])
        first = np.exp(-1j * (offset - slope * lowest) * k)
        first *= np.exp(-0.5 * variance * k**2)  # the blur
        if keep != 1.0:
            first[1:] *= keep  # (1 - s) p + s * (row mass) / bins: only the mean (k = 0) stays
        if slope == 0.0 or self.biases.size < 2:
            spectrum *= first[None, :]
        else:
            ratio = np.exp(1j * (slope * float(self.biases[1] - self.biases[0])) * k)  # row i + 1 over row i
            ramps = np.empty((self.biases.size, k.size), dtype=np.complex128)
            ramps[0] = first
            for i in range(1, self.biases.size):
                np.multiply(ramps[i - 1], ratio, out=ramps[i])
            spectrum *= ramps
        self.p = np.fft.irfft(spectrum, n=self.settings.bins, axis=1)
        np.maximum(self.p, 0.0, out=self.p)  # the round trip's negative ripples (np.clip's values, without its wrapper)
        self._normalise()

    def _diffuse_bias(self) -> None:
        """Diffuse the bias rows by the pending bias random walk (``bias_walk^2 T``, (rad/s)^2):
        the heat equation on the bias grid.

        Explicit steps ``p_i += (s/2) (p_{i+1} - 2 p_i + p_{i-1})``, ``s = variance / step^2 <= 1``
        per step, each adding exactly ``s`` bins^2 of variance to every row away from the edges
        (reflecting edges keep the mass). Unlike a sampled Gaussian kernel, this does not round a
        sub-bin diffusion (``bias_walk^2 T`` is ~1e-4 bin^2 per frame) away to nothing, and it is
        a few array operations on slices rather than a (bias x bias) matrix product, whose BLAS
        threads stalled the node's frame on a busy machine (tens of ms for 41 x 720 cells). The
        walk is applied once it amounts to :data:`BIAS_DIFFUSION_STEP` bins^2 (every ~15 s with
        the defaults; diffusion commutes with the fixes, and nearly with the shifts at this size).
        """
        variance = self._bias_variance
        if self.biases.size < 2 or not variance > 0:
            return
        step = float(self.biases[1] - self.biases[0])
        if variance / step**2 < BIAS_DIFFUSION_STEP:
            return
        self._bias_variance = 0.0
        total = variance / step**2  # bins^2
        n = max(1, math.ceil(total))
        s = total / n
        p = self.p
        for _ in range(n):
            lap = np.empty_like(p)
            lap[1:-1] = p[2:] - 2.0 * p[1:-1] + p[:-2]
            lap[0] = p[1] - p[0]  # reflecting edges: what leaves the grid comes back
            lap[-1] = p[-2] - p[-1]
            p = p + (0.5 * s) * lap
        self.p = p

    def _kidnap_mix(self, share: float) -> None:
        share = min(max(share, 0.0), 1.0)
        if share > 0:  # in place, the same arithmetic as (1 - share) p + share rows / bins
            floor = share * self.p.sum(axis=1, keepdims=True) / self.settings.bins
            self.p *= 1.0 - share
            self.p += floor

    def _normalise(self) -> None:
        total = float(self.p.sum())
        if not total > 0 or not math.isfinite(total):  # every cell ruled out: start over rather than divide by 0
            self.p = np.full_like(self.p, 1.0 / self.p.size)
        else:
            self.p /= total


def _half_circle_moments(headings: NDArray, density: NDArray, centre: float) -> tuple[float, float, float]:
    """Circular mean and std of the density within 90 degrees of ``centre``, and the mass outside."""
    delta = angle_diff(headings, centre)
    near = np.abs(delta) < math.pi / 2
    w, delta = density[near], delta[near]
    mass = float(w.sum())
    if mass <= 0:
        return float(wrap_2pi(centre)), math.pi, 1.0
    w = w / mass
    c, s = float(w @ np.cos(delta)), float(w @ np.sin(delta))
    r = min(math.hypot(c, s), 1.0)
    std = math.sqrt(max(-2.0 * math.log(max(r, 1e-12)), 0.0))
    return float(wrap_2pi(centre + math.atan2(s, c))), std, 1.0 - mass


def _angle_diff(a: float, b: float) -> float:
    """:func:`viscompass.geometry.angle_diff` of two floats, the same operations on Python floats."""
    x = a - b + math.pi
    wrapped = x - TWO_PI * math.floor(x / TWO_PI)
    if wrapped >= TWO_PI or wrapped < 0.0:
        wrapped = 0.0
    return wrapped - math.pi


def _require_finite(**values: float) -> None:
    """A NaN would silently reset the belief (every cell's likelihood NaN): refuse it."""
    bad = [name for name, value in values.items() if not math.isfinite(value)]
    if bad:
        raise ValueError(f"non-finite {', '.join(bad)} given to the heading filter")
