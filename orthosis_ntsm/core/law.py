# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""The non-singular terminal sliding mode law, eqs. (15), (25) and (46) of the paper."""

from __future__ import annotations

import math
from typing import Mapping, NamedTuple

import numpy as np
from orthosis_ntsm.core.limits import CurrentLimit
from orthosis_ntsm.core.params import NTSM_PARAMS
from orthosis_ntsm.core.params import validated

NAN = float('nan')


class LawOutput(NamedTuple):
    """One control step: the command and the internals that produced it (a tuple: cheap)."""

    u: float
    """Command sent [A], after the current limit."""
    u_raw: float
    """Law output before the limit [A]."""
    e: float
    """Tracking error theta_d - theta [rad]."""
    e_dot: float
    """Error rate [rad/s]."""
    s: float
    """Sliding variable, eq. (15); 0 for the PID family."""
    p: float
    """Bound P(theta, theta_dot) of eq. (6); 0 for the PID family."""
    saturated: bool
    """True when the current limit clipped ``u_raw``."""
    valid: bool = True
    """False when an input was non-finite; ``u`` is then 0."""


INVALID = LawOutput(0.0, NAN, NAN, NAN, NAN, NAN, False, False)
"""What every law returns for non-finite input or a bad ``dt``: zero current."""


def inputs_valid(dt: float, *values: float) -> bool:
    """Return True when ``dt`` is finite and >= 0 and every value is finite."""
    return math.isfinite(dt) and dt >= 0.0 and all(map(math.isfinite, values))


def sliding_variable(e, e_dot, alpha_s: float, gamma_s: float):
    """Return s = e + alpha_s |e_dot|^gamma_s sgn(e_dot), eq. (15), for floats or arrays."""
    return e + alpha_s * np.copysign(np.abs(e_dot) ** gamma_s, e_dot)


def sat(s: float, delta: float) -> float:
    """Return the boundary-layer saturation sat_delta(s) of eq. (46)."""
    if s > delta:
        return 1.0
    if s < -delta:
        return -1.0
    return s / delta


class NtsmLaw:
    """
    NTSM current law u(theta, theta_dot, theta_d, ...) with the output limit after it.

    The law is static: it keeps no state between steps, so ``dt`` only has to be valid
    (finite and >= 0). Exponents are applied to absolute values only, so there is no
    negative power and no singularity at e_dot = 0 (paper, after eq. (25)).
    """

    def __init__(self, gains: Mapping[str, float] | None = None,
                 current_limit: float = 8.0, delta_floor: float = 0.0) -> None:
        self.limit = CurrentLimit(current_limit)
        self.delta_floor = float(delta_floor)
        """Least boundary layer [rad] whatever ``delta`` (the sensor's, see velocity.py)."""
        self.set_gains(gains or {})

    @property
    def gains(self) -> dict[str, float]:
        """Return a copy of the gains in force."""
        return dict(self._gains)

    def set_gains(self, gains: Mapping[str, float]) -> None:
        """Replace the given gains (others keep the paper's defaults); all are validated."""
        merged = validated(NTSM_PARAMS, {**getattr(self, '_gains', {}), **gains})
        self._gains = merged
        g = merged
        self._alpha_s, self._gamma_s = g['alpha_s'], g['gamma_s']
        self._alpha_r, self._beta_r, self._gamma_r = g['alpha_r'], g['beta_r'], g['gamma_r']
        self._a0, self._a1, self._a2 = g['a0'], g['a1'], g['a2']
        self._kappa, self._lambda = g['kappa'], g['lambda']
        self._delta = max(g['delta'], self.delta_floor)
        self._inv_as_gs = 1.0 / (g['alpha_s'] * g['gamma_s'])
        self._two_minus_gs = 2.0 - g['gamma_s']

    def reset(self) -> None:
        """Forget history; the NTSM law has none, so this does nothing."""

    def update(self, theta: float, theta_dot: float, theta_d: float, theta_d_dot: float,
               theta_d_ddot: float, dt: float) -> LawOutput:
        """Return the command for one step, eq. (25) with sgn replaced by eq. (46)."""
        isfinite = math.isfinite
        if not (isfinite(theta) and isfinite(theta_dot) and isfinite(theta_d)
                and isfinite(theta_d_dot) and isfinite(theta_d_ddot) and isfinite(dt)
                and dt >= 0.0):
            return INVALID
        e = theta_d - theta
        e_dot = theta_d_dot - theta_dot
        abs_e_dot = abs(e_dot)
        s = e + self._alpha_s * math.copysign(abs_e_dot ** self._gamma_s, e_dot)
        p = self._a0 + self._a1 * abs(math.cos(theta)) + self._a2 * abs(theta_dot)
        switching = (self._beta_r * abs(s) ** self._gamma_r + p + abs(theta_d_ddot)
                     + self._inv_as_gs * abs_e_dot ** self._two_minus_gs + self._kappa)
        u_raw = self._lambda * (self._alpha_r * s + sat(s, self._delta) * switching)
        u, saturated = self.limit.apply(u_raw)
        return LawOutput(u, u_raw, e, e_dot, s, p, saturated)
