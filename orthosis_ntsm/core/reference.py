# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Desired knee trajectories: the paper's sinusoid and a multisine for identification.

Both can fade in smoothly (``smooth_start``) and refuse parameters that would leave the
range of motion minus ``margin``; ``make_reference`` picks one by its ``profile``.
"""

from __future__ import annotations

import math

import numpy as np
from orthosis_ntsm.core.params import RANGE_OF_MOTION
from orthosis_ntsm.core.params import SAFETY_PARAMS
from orthosis_ntsm.core.params import TRAJECTORY_PARAMS
from orthosis_ntsm.core.params import validated
from orthosis_ntsm.core.params import Value
from orthosis_ntsm.errors import ParameterError
from orthosis_ntsm.errors import RangeOfMotionError

MAX_REFERENCE_SPEED = float(next(spec.default for spec in SAFETY_PARAMS
                                 if spec.name == 'max_reference_velocity'))
"""The controller's default limit on the reference speed [rad/s]; a faster multisine is refused."""

MULTISINE_HARMONICS: tuple[int, ...] = (1, 2, 3, 5, 8)
"""
Harmonics k of the base frequency in the multisine; amplitudes ~1/k (equal speeds).

Up to 8: a 13th harmonic raises the jerk so far that two setpoints published 10 ms apart
and 0.1 s ahead (the lock-step runner's rate and lead) differ by more than the controller's
reference guard allows per period when carried to the clock by their Taylor terms.
"""


def _smoothstep(t: float, duration: float) -> tuple[float, float, float]:
    """Return the quintic ramp w(t) from 0 to 1 over ``duration`` and its two derivatives."""
    if duration <= 0.0 or t >= duration:
        return 1.0, 0.0, 0.0
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    x = t / duration
    w = x ** 3 * (10.0 - 15.0 * x + 6.0 * x * x)
    w_dot = 30.0 * x * x * (1.0 - x) ** 2 / duration
    w_ddot = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / duration ** 2
    return w, w_dot, w_ddot


def _check_range(mean: float, amplitude: float, margin: float) -> None:
    """Raise RangeOfMotionError if mean +/- amplitude leaves the range minus the margin."""
    low, high = RANGE_OF_MOTION[0] + margin, RANGE_OF_MOTION[1] - margin
    if mean - amplitude < low or mean + amplitude > high:
        raise RangeOfMotionError(
            f'reference {mean:.4f} +/- {amplitude:.4f} rad leaves the range '
            f'of motion minus the margin, [{low:.4f}, {high:.4f}] rad')


def _smoothstep_array(t: np.ndarray, duration: float) -> tuple[np.ndarray, ...]:
    """Return :func:`_smoothstep` at every element of ``t`` (its formulas, elementwise)."""
    t = np.asarray(t, dtype=float)
    if duration <= 0.0:
        return np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
    x = t / duration
    w = x ** 3 * (10.0 - 15.0 * x + 6.0 * x * x)
    w_dot = 30.0 * x * x * (1.0 - x) ** 2 / duration
    w_ddot = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / duration ** 2
    after, before = t >= duration, t <= 0.0
    return (np.where(after, 1.0, np.where(before, 0.0, w)),
            np.where(after | before, 0.0, w_dot), np.where(after | before, 0.0, w_ddot))


class SinusoidReference:
    """
    theta_d(t) = mean + amplitude sin(frequency t), paper section 4.

    With ``smooth_start > 0`` the oscillation fades in with a quintic ramp w(t):
    theta_d = mean + w(t) amplitude sin(frequency t), so position, velocity and
    acceleration start from the mean at rest. Parameters that would take the reference
    closer than ``margin`` to either end of the range of motion are refused.
    """

    def __init__(self, mean: float = math.pi / 4.0, amplitude: float = math.pi / 6.0,
                 frequency: float = 1.0, smooth_start: float = 0.0,
                 margin: float = 0.05) -> None:
        p = validated(TRAJECTORY_PARAMS, {
            'mean': mean, 'amplitude': amplitude, 'frequency': frequency,
            'smooth_start': smooth_start, 'margin': margin})
        _check_range(p['mean'], p['amplitude'], p['margin'])
        self.mean, self.amplitude = p['mean'], p['amplitude']
        self.frequency, self.smooth_start = p['frequency'], p['smooth_start']
        self.margin = p['margin']

    def sample(self, t: float) -> tuple[float, float, float]:
        """Return (theta_d, theta_d_dot, theta_d_ddot) at scenario time ``t`` [s]."""
        w, w_dot, w_ddot = _smoothstep(t, self.smooth_start)
        omega = self.frequency
        sin, cos = math.sin(omega * t), math.cos(omega * t)
        a = self.amplitude
        y, y_dot, y_ddot = a * sin, a * omega * cos, -a * omega * omega * sin
        return (self.mean + w * y,
                w_dot * y + w * y_dot,
                w_ddot * y + 2.0 * w_dot * y_dot + w * y_ddot)


class MultisineReference:
    """
    theta_d(t) = mean + w(t) c sum_k (1/k) sin(k frequency t + phi_k), k in MULTISINE_HARMONICS.

    An excitation for identification: several speeds and accelerations at every angle.
    Schroeder phases phi_k = -pi k_i (k_i - 1) / K (k_i the index) keep the crest factor low;
    c scales the sum so that its peak over one base period is ``amplitude``. A profile
    whose peak speed (fade-in included) exceeds MAX_REFERENCE_SPEED is refused.
    """

    def __init__(self, mean: float = 1.0, amplitude: float = 0.7, frequency: float = 1.0,
                 smooth_start: float = 2.0, margin: float = 0.05) -> None:
        p = validated(TRAJECTORY_PARAMS, {
            'mean': mean, 'amplitude': amplitude, 'frequency': frequency,
            'smooth_start': smooth_start, 'margin': margin})
        _check_range(p['mean'], p['amplitude'], p['margin'])
        if not p['frequency'] > 0.0:
            raise ParameterError(f"parameter 'frequency' [rad/s] = {frequency!r} must be "
                                 '> 0 for the multisine profile')
        self.mean, self.amplitude = p['mean'], p['amplitude']
        self.frequency, self.smooth_start = p['frequency'], p['smooth_start']
        self.margin = p['margin']
        count = len(MULTISINE_HARMONICS)
        self._k = np.array(MULTISINE_HARMONICS, dtype=float)
        self._phase = -np.pi * np.arange(count) * (np.arange(count) - 1.0) / count
        self._terms = tuple(zip(MULTISINE_HARMONICS, (float(x) for x in self._phase)))
        grid = np.linspace(0.0, 2.0 * np.pi, 8192, endpoint=False)[:, None] * self._k
        self._gain = 1.0
        self._gain = self.amplitude / float(np.max(np.abs(self._shape(grid)[0])))
        base_period = 2.0 * np.pi / self.frequency
        t = np.arange(0.0, self.smooth_start + base_period, 1e-3)
        w, w_dot, _ = _smoothstep_array(t, self.smooth_start)
        y, y_dot, _ = self._shape(self._k * (self.frequency * t[:, None]))
        speed = float(np.max(np.abs(w_dot * y + w * y_dot)))
        self.peak_speed = speed
        """Peak |theta_d_dot| [rad/s] (sampled at 1 ms over the fade-in and one period)."""
        if speed > MAX_REFERENCE_SPEED:
            raise ParameterError(
                f'multisine reference: peak speed {speed:.3f} rad/s exceeds '
                f"{MAX_REFERENCE_SPEED:g} rad/s (the controller's max_reference_velocity); "
                'lower amplitude or frequency, or lengthen smooth_start')

    def _shape(self, k_omega_t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the scaled sum and its two time derivatives; rows of k * omega * t."""
        arg = k_omega_t + self._phase
        sin, cos = np.sin(arg), np.cos(arg)
        c, omega = self._gain, self.frequency
        return (c * np.sum(sin / self._k, axis=-1), c * omega * np.sum(cos, axis=-1),
                -c * omega * omega * np.sum(self._k * sin, axis=-1))

    def sample(self, t: float) -> tuple[float, float, float]:
        """Return (theta_d, theta_d_dot, theta_d_ddot) at scenario time ``t`` [s]."""
        w, w_dot, w_ddot = _smoothstep(t, self.smooth_start)
        omega, y, y_dot, y_ddot = self.frequency, 0.0, 0.0, 0.0
        for k, phase in self._terms:
            arg = k * omega * t + phase
            sin = math.sin(arg)
            y += sin / k
            y_dot += math.cos(arg)
            y_ddot -= k * sin
        c = self._gain
        y, y_dot, y_ddot = c * y, c * omega * y_dot, c * omega * omega * y_ddot
        return (self.mean + w * y,
                w_dot * y + w * y_dot,
                w_ddot * y + 2.0 * w_dot * y_dot + w * y_ddot)


Reference = SinusoidReference | MultisineReference

REFERENCE_KEYS = ('mean', 'amplitude', 'frequency', 'smooth_start', 'margin')
"""The numeric parameters both profiles take."""


def make_reference(values: dict[str, Value]) -> Reference:
    """Return the reference of ``values['profile']`` (default sinusoid) and its numbers."""
    profile = values.get('profile', 'sinusoid')
    kind = {'sinusoid': SinusoidReference, 'multisine': MultisineReference}.get(profile)
    if kind is None:
        raise ParameterError(f"parameter 'profile' = {profile!r} must be one of "
                             'sinusoid, multisine')
    return kind(**{key: float(values[key]) for key in REFERENCE_KEYS if key in values})


Sample = tuple[float, float, float]
"""(theta_d, theta_d_dot, theta_d_ddot)."""


def carried(sample: Sample, h: float) -> Sample:
    """Return ``sample`` carried ``h`` seconds on by its Taylor terms."""
    theta_d, theta_d_dot, theta_d_ddot = sample
    return (theta_d + h * theta_d_dot + 0.5 * h * h * theta_d_ddot,
            theta_d_dot + h * theta_d_ddot, theta_d_ddot)


class SampledReference:
    """
    A reference published every ``period`` s, carried between samples by its Taylor terms.

    This is what the controller node sees when the trajectory publisher runs slower than
    the control loop; the offline simulation uses it to model the same graph.
    """

    def __init__(self, reference: Reference, period: float) -> None:
        if not period > 0.0:
            raise ValueError(f'reference period must be > 0 s, got {period!r}')
        self.reference, self.period = reference, float(period)

    def sample(self, t: float) -> Sample:
        """Return the newest sample at or before ``t`` [s], carried to ``t``."""
        t_j = math.floor(t / self.period + 1e-9) * self.period
        return carried(self.reference.sample(t_j), t - t_j)
