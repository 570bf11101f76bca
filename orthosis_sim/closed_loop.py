# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""Offline closed loop: a scenario and a law at 1 kHz sample-and-hold, no ROS."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from orthosis_ntsm.core.bounds import finite_time_bounds
from orthosis_ntsm.core.controllers import Controller
from orthosis_ntsm.core.law import sliding_variable
from orthosis_ntsm.core.metrics import tracking_metrics
from orthosis_ntsm.core.params import NTSM_PARAMS, validated
from orthosis_ntsm.core.reference import make_reference, Reference, SampledReference
from orthosis_sim.scenario import load_scenario, Scenario
from orthosis_sim.world import SimCore

SERIES = ('t', 'theta', 'theta_dot', 'position', 'theta_d', 'theta_d_dot', 'theta_d_ddot',
          'e', 'e_dot', 's', 'u', 'u_raw', 'saturated', 'tau_human')


@dataclass
class SimResult:
    """
    Time series of one run (one row per control period) and what produced them.

    ``position`` is the encoder reading the controller saw; ``e`` and ``e_dot`` are the
    errors of that reading, as a scorer computes them from ``joint_states``; ``s`` is
    eq. (15) of those errors with the run's (or the paper's) alpha_s and gamma_s.
    """

    scenario: Scenario
    law: str
    gains: dict[str, float]
    series: dict[str, np.ndarray] = field(default_factory=dict)

    def __getattr__(self, name: str) -> np.ndarray:
        """Return the series ``name`` as an attribute, e.g. ``result.theta``."""
        series = self.__dict__.get('series', {})
        if name in series:
            return series[name]
        raise AttributeError(name)

    def metrics(self) -> dict:
        """Return the scores of :func:`orthosis_ntsm.core.metrics.tracking_metrics` and bounds."""
        scores = tracking_metrics(self.t, self.e, self.u,
                                  s=self.s if self.law == 'ntsm' else None,
                                  windows=self.scenario.windows)
        bounds = finite_time_bounds(float(self.e[0]), float(self.e_dot[0]),
                                    surface_gains(self.gains))
        scores.update(bounds.as_dict())
        return scores


def surface_gains(gains: Mapping[str, float]) -> dict[str, float]:
    """Return the NTSM gains in ``gains`` (the paper's for the rest)."""
    names = {spec.name for spec in NTSM_PARAMS}
    return validated(NTSM_PARAMS, {k: v for k, v in gains.items() if k in names})


def reference_of(scenario: Scenario) -> Reference:
    """Return the scenario's reference trajectory."""
    return make_reference(scenario.reference)


def simulate(scenario: Scenario | str, law: str = 'ntsm',
             gains: Mapping[str, float] | None = None, duration: float | None = None,
             settings: Mapping[str, object] | None = None,
             reference_rate_hz: float | None = None) -> SimResult:
    """
    Run ``law`` on ``scenario`` for ``duration`` s (default: the scenario's) and return it.

    Each period: read the encoder, sample the reference at t_k, run the controller
    (filter + law + limit), then advance the plant one period with that current held.
    ``reference_rate_hz`` models a trajectory publisher slower than the loop (the
    controller carries the newest setpoint to t_k); default: the exact reference at t_k.
    """
    if isinstance(scenario, str):
        scenario = load_scenario(scenario)
    gains = dict(gains or {})
    controller = Controller(law, gains, {'current_limit': scenario.current_limit,
                                         'filter_cutoff_hz': scenario.filter_cutoff_hz,
                                         **(settings or {})}, dt=scenario.control_period)
    reference = reference_of(scenario)
    if reference_rate_hz is not None:
        reference = SampledReference(reference, 1.0 / reference_rate_hz)
    core = SimCore(scenario)
    dt = scenario.control_period
    n = int(round((scenario.duration if duration is None else duration) / dt))
    rows = np.empty((n, 11))
    step, sample = controller.step, reference.sample
    for k in range(n):
        t = k * dt
        position = core.measured_position()
        theta_dot = core.theta_dot
        theta_d, theta_d_dot, theta_d_ddot = sample(t)
        out = step(position, theta_dot, theta_d, theta_d_dot, theta_d_ddot, dt)
        rows[k] = (t, core.theta, theta_dot, position, theta_d, theta_d_dot, theta_d_ddot,
                   out.u, out.u_raw, out.saturated, core.tau_human)
        core.step(out.u, k + 1)
    cols = dict(zip(('t', 'theta', 'theta_dot', 'position', 'theta_d', 'theta_d_dot',
                     'theta_d_ddot', 'u', 'u_raw', 'saturated', 'tau_human'), rows.T))
    cols['e'] = cols['theta_d'] - cols['position']
    cols['e_dot'] = cols['theta_d_dot'] - cols['theta_dot']
    g = surface_gains(gains)
    cols['s'] = sliding_variable(cols['e'], cols['e_dot'], g['alpha_s'], g['gamma_s'])
    return SimResult(scenario, law, dict(controller.law.gains),
                     {name: cols[name] for name in SERIES})
