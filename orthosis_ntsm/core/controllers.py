# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""Build a law by name, and the measurement pipeline every controller shares."""

from __future__ import annotations

from typing import Mapping, Protocol

from orthosis_ntsm.errors import ParameterError
from orthosis_ntsm.core.filters import LowPassFilter, VelocityEstimator
from orthosis_ntsm.core.law import LawOutput, NtsmLaw
from orthosis_ntsm.core.params import CONTROLLER_PARAMS, LAWS, NTSM_PARAMS, PID_PARAMS, validated
from orthosis_ntsm.core.pid import PidLaw


class Law(Protocol):
    """What the node and the offline loop need from a control law."""

    def update(self, theta: float, theta_dot: float, theta_d: float, theta_d_dot: float,
               theta_d_ddot: float, dt: float) -> LawOutput:
        """Return the command for one step."""

    def reset(self) -> None:
        """Forget history."""

    def set_gains(self, gains: Mapping[str, float]) -> None:
        """Change gains; takes effect at the next update."""


def gain_names(law: str) -> tuple[str, ...]:
    """Return the gain parameter names ``law`` uses."""
    specs = NTSM_PARAMS if law == 'ntsm' else PID_PARAMS
    return tuple(spec.name for spec in specs)


def make_law(name: str, gains: Mapping[str, float] | None = None,
             current_limit: float = 8.0) -> Law:
    """
    Return the law called ``name`` (ntsm, pid, pi, pd, p) with ``gains``.

    ``gains`` may hold the gains of every law; only those of ``name`` are used.
    """
    if name not in LAWS:
        raise ParameterError(f'parameter {"law"!r} = {name!r} must be one of '
                             + ', '.join(LAWS))
    own = {k: v for k, v in (gains or {}).items() if k in gain_names(name)}
    unknown = set(gains or {}) - set(gain_names('ntsm')) - set(gain_names('pid'))
    if unknown:
        raise ParameterError(f'unknown gain {sorted(unknown)[0]!r}; expected one of '
                             + ', '.join(gain_names('ntsm') + gain_names('pid')))
    if name == 'ntsm':
        return NtsmLaw(own, current_limit)
    return PidLaw(own, name, current_limit)


class Controller:
    """
    Measurement pipeline + law: low-pass the angle, pick or estimate velocity, run the law.

    This is exactly what the ``ntsm_controller`` node does on each tick, so the offline
    loop and the node give the same commands for the same samples.
    """

    def __init__(self, law: str = 'ntsm', gains: Mapping[str, float] | None = None,
                 settings: Mapping[str, object] | None = None, dt: float = 1e-3) -> None:
        self.settings = validated(CONTROLLER_PARAMS, {'law': law, **(settings or {})})
        self.dt = dt
        self.law = make_law(law, gains, float(self.settings['current_limit']))
        self.position_filter = LowPassFilter(float(self.settings['filter_cutoff_hz']), dt)
        self.velocity_estimator = VelocityEstimator(
            float(self.settings['velocity_cutoff_hz']), dt)
        self.estimate_velocity = bool(self.settings['estimate_velocity'])

    def reset(self) -> None:
        """Forget filter and law history."""
        self.position_filter.reset()
        self.velocity_estimator.reset()
        self.law.reset()

    def step(self, position: float, velocity: float | None, theta_d: float,
             theta_d_dot: float, theta_d_ddot: float, dt: float | None = None) -> LawOutput:
        """Return the command for one sample; ``velocity=None`` forces the estimate."""
        dt = self.dt if dt is None else dt
        theta = self.position_filter.update(position)
        if self.estimate_velocity or velocity is None:
            velocity = self.velocity_estimator.update(theta, dt)
        return self.law.update(theta, velocity, theta_d, theta_d_dot, theta_d_ddot, dt)
