# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""Offline closed loop: a scenario and a law at 1 kHz sample-and-hold, no ROS."""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field
from typing import Mapping

import numpy as np
from orthosis_ntsm.core.bounds import finite_time_bounds
from orthosis_ntsm.core.bounds import within_bounds
from orthosis_ntsm.core.controllers import Controller
from orthosis_ntsm.core.law import sliding_variable
from orthosis_ntsm.core.metrics import tracking_metrics
from orthosis_ntsm.core.params import NTSM_PARAMS
from orthosis_ntsm.core.params import validated
from orthosis_ntsm.core.reference import make_reference
from orthosis_ntsm.core.reference import Reference
from orthosis_ntsm.core.reference import SampledReference
from orthosis_sim import batch_kernel
from orthosis_sim.scenario import load_scenario
from orthosis_sim.scenario import Scenario
from orthosis_sim.world import SimCore

SERIES = ('t', 'theta', 'theta_dot', 'position', 'velocity', 'theta_d', 'theta_d_dot',
          'theta_d_ddot', 'e', 'e_dot', 's', 'u', 'u_raw', 'saturated', 'tau_human')
COLUMNS = ('t', 'theta', 'theta_dot', 'position', 'velocity', 'theta_d', 'theta_d_dot',
           'theta_d_ddot', 'u', 'u_raw', 'saturated', 'tau_human')


@dataclass
class SimResult:
    """
    Time series of one run (one row per control period) and what produced them.

    ``position`` is the encoder reading the controller saw and ``velocity`` the velocity
    its law used (estimated, or the drive's when told so); ``e`` = theta_d - position and
    ``e_dot`` = theta_d_dot - velocity are the errors the controller sees; ``s`` is
    eq. (15) of those errors with the run's (or the paper's) alpha_s and gamma_s.
    ``theta`` and ``theta_dot`` are the plant's true state, for reference only.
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
        """
        Return the scores of :func:`orthosis_ntsm.core.metrics.tracking_metrics` and bounds.

        e, e_dot and s are the plant's (true state against the reference), so the scores
        and the bounds (eq. 47 from e(0), e_dot(0)) measure the knee, not the controller's
        view of it; ``velocity_source`` says so and ``sensing`` what the controller was
        given. tr and ts lie inside the bounds only when they do in every relative band.
        """
        ntsm = self.law == 'ntsm'
        g = surface_gains(self.gains)
        e = self.theta_d - self.theta
        e_dot = self.theta_d_dot - self.theta_dot
        s = sliding_variable(e, e_dot, g['alpha_s'], g['gamma_s']) if ntsm else None
        scores = tracking_metrics(self.t, e, self.u, s=s, windows=self.scenario.windows,
                                  delta=self.gains['delta'] if ntsm else None)
        bounds = finite_time_bounds(float(e[0]), float(e_dot[0]), g)
        scores.update(bounds.as_dict())
        scores.update(within_bounds(scores['bands'], bounds))
        scores['velocity_source'] = 'plant'
        scores['sensing'] = self.scenario.sensing()
        return scores


def surface_gains(gains: Mapping[str, float]) -> dict[str, float]:
    """Return the NTSM gains in ``gains`` (the paper's for the rest)."""
    names = {spec.name for spec in NTSM_PARAMS}
    return validated(NTSM_PARAMS, {k: v for k, v in gains.items() if k in names})


def run_settings(scenario: Scenario,
                 settings: Mapping[str, object] | None = None) -> dict[str, object]:
    """
    Return the controller settings a scenario runs with, ``settings`` on top.

    With ideal sensing the controller takes the (exact) velocity of the sample instead
    of its estimate: that and the sensor are the whole reference case. The controller is
    told the scenario's sensor (``sensor_*``, ``SensorConfig.controller_settings``), from
    which the ``kalman`` estimator sets its measurement noise and NTSM its least boundary
    layer.
    """
    base: dict[str, object] = {'current_limit': scenario.current_limit,
                               'filter_cutoff_hz': scenario.filter_cutoff_hz,
                               **scenario.encoder.controller_settings(
                                   scenario.orthosis.gear_ratio)}
    if scenario.encoder.ideal:
        base['estimate_velocity'] = False
    return {**base, **(settings or {})}


def reference_of(scenario: Scenario) -> Reference:
    """Return the scenario's reference trajectory."""
    return make_reference(scenario.reference)


def simulate(scenario: Scenario | str, law: str = 'ntsm',
             gains: Mapping[str, float] | None = None, duration: float | None = None,
             settings: Mapping[str, object] | None = None,
             reference_rate_hz: float | None = None,
             ideal_sensing: bool = False, compiled: bool | None = None) -> SimResult:
    """
    Run ``law`` on ``scenario`` for ``duration`` s (default: the scenario's) and return it.

    Each period: read the sensor, sample the reference at t_k, run the controller
    (filter + velocity + law + limit), then advance the plant one period with that current
    held. ``reference_rate_hz`` models a trajectory publisher slower than the loop (the
    controller carries the newest setpoint to t_k); default: the exact reference at t_k.
    ``ideal_sensing`` gives the controller the exact state (see :func:`run_settings`).
    The loop runs compiled (``batch_kernel``) when numba is there, unless ``compiled`` is
    False: then, or without numba, it runs the scalar Python code, the reference the
    compiled loop follows to rounding.
    """
    if isinstance(scenario, str):
        scenario = load_scenario(scenario)
    if ideal_sensing:
        scenario = scenario.with_ideal_sensing()
    gains = dict(gains or {})
    controller = Controller(law, gains, run_settings(scenario, settings),
                            dt=scenario.control_period)
    reference = reference_of(scenario)
    if reference_rate_hz is not None:
        reference = SampledReference(reference, 1.0 / reference_rate_hz)
    dt = scenario.control_period
    n = int(round((scenario.duration if duration is None else duration) / dt))
    cols = None
    if compiled is not False and batch_kernel.enabled():
        ref = batch_kernel.reference_table(reference, n, dt)
        rows = batch_kernel.simulate_block([(scenario, controller)], ref[None], [0], n)
        if rows is not None:
            cols = dict(zip(batch_kernel.OUT, rows[0]))
            cols.update(t=np.arange(n) * dt, theta_d=ref[:, 0], theta_d_dot=ref[:, 1],
                        theta_d_ddot=ref[:, 2])
    if cols is None:
        cols = _loop(scenario, controller, reference, n)
    cols['e'] = cols['theta_d'] - cols['position']
    cols['e_dot'] = cols['theta_d_dot'] - cols['velocity']
    g = surface_gains(gains)
    cols['s'] = sliding_variable(cols['e'], cols['e_dot'], g['alpha_s'], g['gamma_s'])
    return SimResult(scenario, law, dict(controller.law.gains),
                     {name: cols[name] for name in SERIES})


def _loop(scenario: Scenario, controller: Controller, reference, n: int) -> dict:
    """Return the ``COLUMNS`` of ``n`` periods stepped by the scalar Python code."""
    core = SimCore(scenario)
    dt = scenario.control_period
    rows = np.empty((n, len(COLUMNS)))
    step, sample = controller.step, reference.sample
    for k in range(n):
        t = k * dt
        position, velocity = core.reading
        theta_d, theta_d_dot, theta_d_ddot = sample(t)
        out = step(position, velocity, theta_d, theta_d_dot, theta_d_ddot, dt)
        rows[k] = (t, core.theta, core.theta_dot, position, theta_d_dot - out.e_dot,
                   theta_d, theta_d_dot, theta_d_ddot, out.u, out.u_raw, out.saturated,
                   core.tau_human)
        core.step(out.u, k + 1)
    return dict(zip(COLUMNS, rows.T))
