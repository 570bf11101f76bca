# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Many offline runs stepped together: ``closed_loop.simulate`` over numpy arrays.

``simulate_batch`` gives each case the ``SimResult`` that ``simulate`` gives it, at a
fraction of the time per run. With numba the runs go through the compiled loop of
``batch_kernel`` a block at a time; without it the plant, human torque, encoder and
controller of every run advance in one numpy operation, every operation the scalar
code's in its order (bit-identical to the scalar loop, test_batch). Cases of different
control periods, sub-steps or lengths are run as separate groups.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field
from dataclasses import replace
from typing import Iterable, Iterator, Mapping, Sequence

import numpy as np
from orthosis_ntsm.core.batch_control import BatchController
from orthosis_ntsm.core.controllers import Controller
from orthosis_ntsm.core.law import sliding_variable
from orthosis_sim import batch_kernel
from orthosis_sim import batch_plant
from orthosis_sim.batch_plant import PlantArrays
from orthosis_sim.batch_world import HumanArrays
from orthosis_sim.batch_world import SensorArrays
from orthosis_sim.closed_loop import reference_of
from orthosis_sim.closed_loop import run_settings
from orthosis_sim.closed_loop import SERIES
from orthosis_sim.closed_loop import SimResult
from orthosis_sim.closed_loop import simulate
from orthosis_sim.closed_loop import surface_gains
from orthosis_sim.scenario import Scenario

METRIC_SERIES = ('t', 'theta', 'theta_dot', 'theta_d', 'theta_d_dot', 'u')
"""The series ``SimResult.metrics`` reads; the default of ``simulate_batch``."""
_PER_RUN = ('theta', 'theta_dot', 'position', 'velocity', 'u', 'u_raw', 'saturated',
            'tau_human')
_NEEDED = ('theta', 'theta_dot', 'position', 'velocity', 'u')
_REFERENCE = ('theta_d', 'theta_d_dot', 'theta_d_ddot')
BLOCK = 48
"""Runs the compiled loop steps side by side (their arithmetic overlaps in the processor)."""


@dataclass(frozen=True)
class Case:
    """One run of ``simulate``: its scenario, law, gains, length and controller settings."""

    scenario: Scenario
    law: str = 'ntsm'
    gains: Mapping[str, float] = field(default_factory=dict)
    duration: float | None = None
    settings: Mapping[str, object] | None = None

    @property
    def steps(self) -> int:
        """Return the number of control periods of the run."""
        s = self.scenario
        return int(round((s.duration if self.duration is None else self.duration)
                         / s.control_period))

    def controller(self) -> Controller:
        """Return the scalar controller ``simulate`` would build for this case."""
        s = self.scenario
        return Controller(self.law, dict(self.gains), run_settings(s, self.settings),
                          dt=s.control_period)


def simulate_batch(cases: Sequence[Case], series: Iterable[str] = METRIC_SERIES,
                   compiled: bool | None = None) -> list[SimResult]:
    """Return ``simulate(case...)`` of every case, in order, keeping only ``series``."""
    results: list[SimResult | None] = [None] * len(cases)
    for i, result in iter_batch(cases, series, compiled):
        results[i] = result
    return results  # type: ignore[return-value]


def warm_up(cases: Sequence[Case]) -> None:
    """
    Load the compiled loop in this process (two periods of the first case).

    A process pool forked afterwards inherits it, so its workers do not each load it.
    """
    if cases and batch_kernel.enabled():
        case = cases[0]
        simulate_batch([replace(case, duration=2 * case.scenario.control_period)], ('t',))


def iter_batch(cases: Sequence[Case], series: Iterable[str] = METRIC_SERIES,
               compiled: bool | None = None) -> Iterator[tuple[int, SimResult]]:
    """
    Yield (index, result) of every case, one result alive at a time per group.

    With numba (unless ``compiled`` is False) the runs go through the compiled loop,
    ``BLOCK`` at a time; else through the numpy arrays below, all of a group together.
    """
    names = tuple(series)
    unknown = set(names) - set(SERIES)
    if unknown:
        raise ValueError(f'unknown series {sorted(unknown)[0]!r}')
    groups: dict[tuple, list[int]] = {}
    for i, case in enumerate(cases):
        key = (case.scenario.control_period, case.scenario.substeps, case.steps)
        groups.setdefault(key, []).append(i)
    for members in groups.values():
        # the runs with a passive knee first: the plant's exponentials then take a block
        members.sort(key=lambda i: cases[i].scenario.plant.passive_knee is None)
    run_group = _run_group
    if compiled is not False and batch_kernel.enabled():
        run_group = _run_compiled
    for (dt, substeps, steps), members in groups.items():
        group = [cases[i] for i in members]
        yield from zip(members, run_group(group, float(dt), substeps, steps, names))


def _references(scenarios: Sequence[Scenario]):
    """Return the distinct references and, per run, the index of its own."""
    keys: dict[tuple, int] = {}
    index = [keys.setdefault(tuple(sorted(s.reference.items())), len(keys))
             for s in scenarios]
    refs = [None] * len(keys)
    for s, i in zip(scenarios, index):
        refs[i] = refs[i] or reference_of(s)
    return refs, np.array(index)


def _run_compiled(cases: Sequence[Case], dt: float, substeps: int, n: int,
                  names: tuple[str, ...]) -> Iterator[SimResult]:
    """Run cases that share the control period, sub-steps and length, compiled."""
    scenarios = [c.scenario for c in cases]
    refs, ref_index = _references(scenarios)
    tables = np.stack([batch_kernel.reference_table(ref, n, dt) for ref in refs])
    t = np.arange(n) * dt
    kept = [name for name in batch_kernel.OUT if name in names
            or (name in ('position', 'velocity') and {'e', 'e_dot', 's'} & set(names))]
    for first in range(0, len(cases), BLOCK):
        block = cases[first:first + BLOCK]
        controllers = [c.controller() for c in block]
        index = ref_index[first:first + BLOCK]
        rows = batch_kernel.simulate_block([(c.scenario, ctl) for c, ctl in
                                            zip(block, controllers)], tables, index, n, kept)
        if rows is None:  # a value went non-finite: the scalar loop raises what it raises
            for c in block:
                alone = simulate(c.scenario, c.law, c.gains, c.duration, c.settings,
                                 compiled=False)
                yield SimResult(alone.scenario, alone.law, alone.gains,
                                {name: alone.series[name] for name in SERIES if name in names})
            continue
        for r, (case, controller) in enumerate(zip(block, controllers)):
            cols = dict(zip(kept, rows[r]))
            cols.update(zip(_REFERENCE, tables[index[r]].T))
            cols['t'] = t
            yield _result(case, controller, cols, names)


def _result(case: Case, controller: Controller, cols: dict,
            names: tuple[str, ...]) -> SimResult:
    """Return the ``SimResult`` of one run's recorded columns (``s`` and the errors added)."""
    if {'e', 'e_dot', 's'} & set(names):
        cols['e'] = cols['theta_d'] - cols['position']
        cols['e_dot'] = cols['theta_d_dot'] - cols['velocity']
        g = surface_gains(dict(case.gains))
        cols['s'] = sliding_variable(cols['e'], cols['e_dot'], g['alpha_s'], g['gamma_s'])
    return SimResult(case.scenario, case.law, dict(controller.law.gains),
                     {name: cols[name] for name in SERIES if name in names})


def _run_group(cases: Sequence[Case], dt: float, substeps: int, n: int,
               names: tuple[str, ...]) -> Iterator[SimResult]:
    """Run cases that share the control period, sub-steps and length."""
    scenarios = [c.scenario for c in cases]
    controllers = [c.controller() for c in cases]
    control = BatchController(controllers)
    plant = batch_plant.Stepper(PlantArrays.of([s.plant for s in scenarios]))
    human = HumanArrays([s.human for s in scenarios], np.arange(n + 1) * dt)
    sensor = SensorArrays(scenarios, n)
    refs, ref_index = _references(scenarios)
    theta = np.array([float(s.initial_theta) for s in scenarios])
    theta_dot = np.array([float(s.initial_theta_dot) for s in scenarios])
    tau_actuator = np.zeros(len(cases))
    tau_human = human.torque(0, 0.0, theta_dot, tau_actuator)
    kept = [name for name in _PER_RUN if name in names or name in _NEEDED]
    rec = {name: np.empty((n, len(cases))) for name in kept}
    writes = [(rec[name], _PER_RUN.index(name)) for name in kept]
    ref_rec = np.array([[ref.sample(k * dt) for ref in refs] for k in range(n)]).reshape(
        n, len(refs), 3)
    if len(refs) == 1:
        ref_rows = ref_rec[:, 0].tolist()
    else:
        ref_rows = [ref_rec[k][ref_index].T for k in range(n)]
    torque_constant = plant.p.torque_constant
    for k in range(n):
        position, velocity = sensor.read(k, theta, theta_dot)
        theta_d, theta_d_dot, theta_d_ddot = ref_rows[k]
        u, u_raw, saturated, e_dot = control.step(position, velocity, theta_d, theta_d_dot,
                                                  theta_d_ddot, dt)
        row = (theta, theta_dot, position, theta_d_dot - e_dot, u, u_raw, saturated,
               tau_human)
        for dest, i in writes:
            dest[k] = row[i]
        theta, theta_dot = plant.step(theta, theta_dot, u, tau_human, dt, substeps)
        tau_human = human.torque(k + 1, (k + 1) * dt, theta_dot, torque_constant * u)
    t = np.arange(n) * dt
    for r, (case, controller) in enumerate(zip(cases, controllers)):
        cols = {name: rec[name][:, r] for name in kept}
        cols.update(zip(_REFERENCE, ref_rec[:, ref_index[r]].T))
        cols['t'] = t
        yield _result(case, controller, cols, names)
