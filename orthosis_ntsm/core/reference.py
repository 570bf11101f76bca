# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""Desired knee trajectories: the paper's sinusoid, with an optional smooth start."""

from __future__ import annotations

import math

from orthosis_ntsm.errors import RangeOfMotionError
from orthosis_ntsm.core.params import RANGE_OF_MOTION, TRAJECTORY_PARAMS, validated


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
        low, high = RANGE_OF_MOTION[0] + p['margin'], RANGE_OF_MOTION[1] - p['margin']
        if p['mean'] - p['amplitude'] < low or p['mean'] + p['amplitude'] > high:
            raise RangeOfMotionError(
                f'reference {p["mean"]:.4f} +/- {p["amplitude"]:.4f} rad leaves the range '
                f'of motion minus the margin, [{low:.4f}, {high:.4f}] rad')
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

    def __init__(self, reference: SinusoidReference, period: float) -> None:
        if not period > 0.0:
            raise ValueError(f'reference period must be > 0 s, got {period!r}')
        self.reference, self.period = reference, float(period)

    def sample(self, t: float) -> Sample:
        """Return the newest sample at or before ``t`` [s], carried to ``t``."""
        t_j = math.floor(t / self.period + 1e-9) * self.period
        return carried(self.reference.sample(t_j), t - t_j)
