# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Velocity from the encoder angle: four estimators with one interface.

- ``difference``: the paper's reading, a backward difference of the low-passed angle,
  then a first-order low-pass on the result.
- ``levant``: Levant's robust exact differentiator (second order, 2003), model-free and
  made for sliding-mode loops; ``lipschitz`` bounds |theta'''|.
- ``observer``: a Luenberger observer (the steady-state form of a Kalman filter) of
  theta, theta_dot and a lumped disturbance, driven by the known current command with a
  nominal input gain b = cm/J; its three poles sit at ``bandwidth_hz``.
- ``kalman``: the observer's model and steps with the steady-state Kalman gain instead:
  measurement noise from the sensor the controller is told about (angle noise^2 plus a
  count^2/12 of quantisation), process noise a white jerk of d (``kalman_disturbance_psd``).
  The law reads its angle estimate too (``angle``), in place of the low-passed reading.

Each has ``reset()`` and ``update(theta, current, dt) -> velocity``: ``theta`` is the
newest angle [rad], ``current`` the command [A] held since the previous angle (only the
observer uses it). The first sample initialises the state with zero velocity. A
non-finite angle returns NaN and leaves the state untouched; ``dt <= 0`` repeats the last
estimate. The arithmetic is numpy's, so the same objects step arrays of runs.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from orthosis_ntsm.core.filters import LowPassFilter
from orthosis_ntsm.errors import ParameterError

ESTIMATORS = ('kalman', 'observer', 'levant', 'difference')
"""Names of the estimators, the default first."""

SENSOR_PLACEMENTS = ('joint', 'motor')
"""Where the encoder the controller is told about sits: knee axis or motor."""

LEVANT_GAINS = (1.1, 1.5, 2.0)
"""lambda_0, lambda_1, lambda_2 of the second-order differentiator (Levant 2003)."""


def _positive(value: float, name: str) -> float:
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(f'parameter {name!r} = {value!r} must be > 0')
    return float(value)


def finite(x) -> bool:
    """Return True when the float or every element of the array ``x`` is finite."""
    if isinstance(x, float):
        return math.isfinite(x)
    return bool(np.all(np.isfinite(x)))


def _usable(theta, dt) -> tuple[bool, bool]:
    """Return (theta finite, dt > 0) for a float or an array sample."""
    return finite(theta), math.isfinite(dt) and dt > 0.0


class DifferenceEstimator:
    """Backward difference of successive angles, then a first-order low-pass."""

    def __init__(self, cutoff_hz: float = 20.0, dt: float = 1e-3) -> None:
        self._smooth = LowPassFilter(cutoff_hz, dt, 'velocity_cutoff_hz')
        self.reset()

    def reset(self) -> None:
        """Forget the state."""
        self._smooth.reset()
        self._last = None
        self._v = 0.0

    def update(self, theta, current=0.0, dt: float = 1e-3):
        """Return the velocity estimate [rad/s] after the angle ``theta``."""
        finite, forward = _usable(theta, dt)
        if not finite:
            return math.nan
        if self._last is None:
            self._last = theta
            self._v = self._smooth.update(0.0 * theta)
            return self._v
        if not forward:
            return self._v
        raw = (theta - self._last) / dt
        self._last = theta
        self._v = self._smooth.update(raw)
        return self._v


class _StateEstimator:
    """Shared stepping of the estimators whose state is (angle, velocity, third state)."""

    dt = 1e-3

    def reset(self) -> None:
        """Forget the state."""
        self._x = None

    def update(self, theta, current=0.0, dt: float | None = None):
        """Return the velocity estimate [rad/s] after the angle ``theta``."""
        dt = self.dt if dt is None else dt
        if theta.__class__ is float:   # the node's case: no numpy call per tick
            finite, forward = math.isfinite(theta), math.isfinite(dt) and dt > 0.0
        else:
            finite, forward = _usable(theta, dt)
        if not finite:
            return math.nan
        if self._x is None:
            self._x = (theta, 0.0 * theta, 0.0 * theta)
        elif forward:
            self._x = self._advance(self._x, theta, current, dt)
        return self._x[1]

    def _advance(self, x, theta, current, dt):
        raise NotImplementedError


class LevantDifferentiator(_StateEstimator):
    """
    Levant's second-order robust exact differentiator, explicit Euler at the sample rate.

    z0 tracks theta, z1 its derivative (the output), z2 the second derivative:
    v0 = z1 - l2 L^(1/3) |z0 - f|^(2/3) sgn(z0 - f),
    v1 = z2 - l1 L^(1/2) |z1 - v0|^(1/2) sgn(z1 - v0),
    z0' = v0, z1' = v1, z2' = -l0 L sgn(z2 - v1).
    """

    def __init__(self, lipschitz: float = 5000.0) -> None:
        self.lipschitz = _positive(lipschitz, 'levant_lipschitz')
        gain = self.lipschitz
        self._k = (LEVANT_GAINS[0] * gain, LEVANT_GAINS[1] * gain ** 0.5,
                   LEVANT_GAINS[2] * gain ** (1.0 / 3.0))
        self.reset()

    def _advance(self, x, theta, current, dt):
        z0, z1, z2 = x
        k0, k1, k2 = self._k
        d0 = z0 - theta
        v0 = z1 - k2 * np.cbrt(d0 * d0) * np.sign(d0)
        d1 = z1 - v0
        v1 = z2 - k1 * np.sqrt(np.abs(d1)) * np.sign(d1)
        return z0 + dt * v0, z1 + dt * v1, z2 - dt * k0 * np.sign(z2 - v1)


class DisturbanceObserver(_StateEstimator):
    """
    Observer of x = (theta, theta_dot, d) for theta'' = b i + d, d a slow disturbance.

    Per sample: predict x over dt with the current i held (exact for the model), then
    correct with the angle, x += K (theta - x0). K places the three poles of the error
    dynamics at exp(-2 pi bandwidth_hz dt); that is the steady-state Kalman gain of some
    pair of process and measurement noise, tuned by one number.
    """

    def __init__(self, bandwidth_hz: float = 5.0, input_gain: float = 2.5,
                 dt: float = 1e-3) -> None:
        self.bandwidth_hz = _positive(bandwidth_hz, 'observer_bandwidth_hz')
        if not (math.isfinite(input_gain) and input_gain >= 0.0):
            raise ParameterError(f"parameter 'observer_input_gain' = {input_gain!r} "
                                 'must be >= 0')
        self.input_gain = float(input_gain)
        self.dt = _positive(dt, 'observer dt')
        self._gain = self._gain_at(self.dt)
        self.reset()

    def _gain_at(self, dt: float) -> tuple[float, float, float]:
        return observer_gain(self.bandwidth_hz, dt)

    def _advance(self, x, theta, current, dt):
        x0, x1, x2 = x
        if dt != self.dt:
            self.dt, self._gain = dt, self._gain_at(dt)
        accel = self.input_gain * current + x2
        x0 = x0 + dt * x1 + 0.5 * dt * dt * accel
        x1 = x1 + dt * accel
        k0, k1, k2 = self._gain
        r = theta - x0
        return x0 + k0 * r, x1 + k1 * r, x2 + k2 * r


class SensorKalman(DisturbanceObserver):
    """
    The observer with the steady-state Kalman gain of its sensor instead of a bandwidth.

    ``measurement_variance`` [rad^2] is the angle's error (``sensor_variance``), and
    ``disturbance_psd`` [rad^2/s^5] the white jerk that drives d. Same model, prediction
    and correction as :class:`DisturbanceObserver`; only K differs. ``angle`` is the
    filter's estimate of theta after the last correction, the angle the law reads.
    """

    law_reads_angle = True
    """The controller hands the law ``angle`` instead of the low-passed reading."""

    def __init__(self, measurement_variance: float, disturbance_psd: float = 0.003,
                 input_gain: float = 2.5, dt: float = 1e-3) -> None:
        self.measurement_variance = max(float(measurement_variance), MIN_VARIANCE)
        self.disturbance_psd = _positive(disturbance_psd, 'kalman_disturbance_psd')
        self._gains: dict[float, tuple[float, float, float]] = {}
        self._nominal_dt = round(float(dt), 5)   # the period, as a replay measures it too
        super().__init__(1.0, input_gain, dt)

    def _gain_at(self, dt: float) -> tuple[float, float, float]:
        # A real-time tick's dt jitters by microseconds, and the steady-state gain barely
        # moves with it: a dt within 5 % of the nominal period takes that period's gain (one
        # Riccati solve, at the start), so a tick never waits on a solve; another dt is
        # solved at its value rounded to 10 us and remembered. The node and a replay of its
        # ticks give the same commands.
        nominal = self._nominal_dt
        key = nominal if abs(dt - nominal) <= 0.05 * nominal else round(dt, 5)
        if key not in self._gains:
            if len(self._gains) > 256:
                self._gains.clear()
            self._gains[key] = kalman_gain(key, self.measurement_variance,
                                           self.disturbance_psd)
        return self._gains[key]

    @property
    def angle(self):
        """Return the estimate of theta [rad] after the last sample (NaN before one)."""
        return math.nan if self._x is None else self._x[0]


MIN_VARIANCE = 1e-14
"""Floor of the Kalman filter's measurement variance [rad^2] (10 nrad): an exact angle."""


def sensor_variance(counts: int, placement: str, gear: float, noise: float) -> float:
    """
    Return the variance [rad^2] of the angle a sensor gives: noise^2 + q^2/12.

    q = 2 pi / (counts, times ``gear`` for a ``motor`` placement) is one count at the knee;
    ``counts`` 0 is no quantisation.
    """
    variance = float(noise) ** 2
    if counts > 0:
        q = 2.0 * math.pi / (counts * (gear if placement == 'motor' else 1.0))
        variance += q * q / 12.0
    return variance


def sensor_variance_of(settings) -> float:
    """Return :func:`sensor_variance` of the ``sensor_*`` controller settings."""
    return sensor_variance(int(settings['sensor_counts']), str(settings['sensor_placement']),
                           float(settings['sensor_gear']), float(settings['sensor_noise']))


def boundary_layer_floor(settings) -> float:
    """
    Return the least boundary layer [rad] for the stated sensor.

    It is ``sensor_boundary_layer`` times the angle's standard deviation (noise and a
    count's quantisation), 0 when off.
    """
    return float(settings['sensor_boundary_layer']) * math.sqrt(sensor_variance_of(settings))


@functools.lru_cache(maxsize=4096)
def kalman_gain(dt: float, r: float, disturbance_psd: float) -> tuple[float, float, float]:
    """
    Return the steady-state gain K of the filter after its prediction step.

    Remembered per (dt, r, psd): a tuning builds the same plants' filters for every gain
    set, and each solve costs about a millisecond.
    """
    from scipy.linalg import solve_discrete_are
    a = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    c = np.array([[1.0, 0.0, 0.0]])
    q = np.diag([0.0, 0.0, disturbance_psd * dt])
    p = solve_discrete_are(a.T, c.T, q, np.array([[r]]))
    k = (p @ c.T / (c @ p @ c.T + r)).ravel()
    return float(k[0]), float(k[1]), float(k[2])


def observer_gain(bandwidth_hz: float, dt: float) -> tuple[float, float, float]:
    """
    Return K for the observer: a triple pole of (I - K C) A at p = exp(-2 pi f dt).

    Ackermann's formula for A - K C' with C' = C A (as (I - K C) A = A - K C A), solved in
    closed form for this A: K = (1 - p^3, 3 (1 - p)^2 (1 + p) / (2 dt), (1 - p)^3 / dt^2).
    A real-time tick has its own dt, so this runs every tick.
    """
    pole = math.exp(-2.0 * math.pi * bandwidth_hz * dt)
    q = -math.expm1(-2.0 * math.pi * bandwidth_hz * dt)   # 1 - p, without cancellation
    return (q * (1.0 + pole + pole * pole), 1.5 * q * q * (1.0 + pole) / dt,
            q * q * q / (dt * dt))


def make_estimator(name: str, settings, dt: float):
    """Return the estimator ``name`` with the controller ``settings`` that tune it."""
    if name == 'difference':
        return DifferenceEstimator(float(settings['velocity_cutoff_hz']), dt)
    if name == 'levant':
        return LevantDifferentiator(float(settings['levant_lipschitz']))
    if name == 'observer':
        return DisturbanceObserver(float(settings['observer_bandwidth_hz']),
                                   float(settings['observer_input_gain']), dt)
    if name == 'kalman':
        return SensorKalman(sensor_variance_of(settings),
                            float(settings['kalman_disturbance_psd']),
                            float(settings['observer_input_gain']), dt)
    raise ParameterError(f"parameter 'velocity_estimator' = {name!r} must be one of "
                         + ', '.join(ESTIMATORS))
