# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The compiled closed loop (``orthosis_sim.batch_kernel``) follows the scalar Python code.

``simulate`` runs compiled when numba is there; ``compiled=False`` runs the scalar loop
that the controller node's core is. They are held to 1e-9 rad and 1e-9 A (test_batch says
why that tolerance and not the bit); the pieces (plant sub-step alone and a block's in
SIMD lanes, law, human torque, the noise tables) are compared one call at a time.
Without numba, or with ORTHOSIS_NUMBA=0, everything still runs, and says so once on
stderr.
"""

from dataclasses import replace
import math
import os
from pathlib import Path
import random
import subprocess
import sys

import numpy as np
from orthosis_ntsm.core.controllers import Controller
from orthosis_sim import batch_kernel
from orthosis_sim import kernel_noise
from orthosis_sim import kernel_plant
from orthosis_sim.closed_loop import run_settings
from orthosis_sim.closed_loop import SERIES
from orthosis_sim.closed_loop import simulate
from orthosis_sim.human import EffortWindow
from orthosis_sim.human import HumanTorque
from orthosis_sim.plant import _make_substep
from orthosis_sim.scenario import load_scenario
from orthosis_sim.scenario import scenario_names
import pytest

TOLERANCE = 1e-9
REPO_ROOT = Path(__file__).resolve().parent.parent
needs_numba = pytest.mark.skipif(batch_kernel.numba is None, reason='numba not installed')


@needs_numba
@pytest.mark.parametrize('name', scenario_names())
@pytest.mark.parametrize('law', ['ntsm', 'pid'])
def test_simulate_compiled_equals_the_scalar_loop_on_every_scenario(name, law):
    for rate in (None, 100.0):
        got = simulate(name, law, duration=3.0, reference_rate_hz=rate)
        want = simulate(name, law, duration=3.0, reference_rate_hz=rate, compiled=False)
        for series in SERIES:
            np.testing.assert_allclose(got.series[series], want.series[series], rtol=0.0,
                                       atol=TOLERANCE, err_msg=series)


@needs_numba
@pytest.mark.parametrize('law', ['ntsm', 'pid'])
def test_the_compiled_loop_runs_the_kalman_estimator_like_the_scalar_loop(law):
    scenario = load_scenario('comparison')
    scenario = replace(scenario, encoder=replace(scenario.encoder, counts_per_rev=8192))
    settings = {'velocity_estimator': 'kalman', 'kalman_disturbance_psd': 0.01}
    got = simulate(scenario, law, duration=3.0, settings=settings)
    want = simulate(scenario, law, duration=3.0, settings=settings, compiled=False)
    for series in SERIES:
        np.testing.assert_allclose(got.series[series], want.series[series], rtol=0.0,
                                   atol=TOLERANCE, err_msg=series)
    other = simulate(scenario, law, duration=3.0)
    assert not np.array_equal(got.series['velocity'], other.series['velocity'])


@needs_numba
def test_the_compiled_sub_step_equals_the_plant_from_any_state():
    rng = random.Random(4)
    base = load_scenario('subject1')
    controller = Controller('ntsm', {}, run_settings(base))
    for coulomb in (0.0, 0.4, 2.0):
        for knee in (base.plant.passive_knee, None):
            plant = replace(base.plant, coulomb=coulomb, stiction=1.5 * coulomb,
                            passive_knee=knee)
            P = batch_kernel.pack(replace(base, plant=plant), controller)[0]
            substep = _make_substep(plant)
            for _ in range(300):
                th = rng.choice([rng.uniform(-0.01, 2.1), 0.0, 2.0 * math.pi / 3.0 + 1e-3])
                v = rng.choice([0.0, rng.uniform(-0.01, 0.01), rng.uniform(-3.0, 3.0)])
                tau = rng.uniform(-30.0, 30.0)
                want = substep(th, v, tau, 2.5e-4)
                if P[11]:
                    got = kernel_plant._rk4(th, v, tau, 2.5e-4, P)
                else:
                    stuck, sign = kernel_plant._stick(th, v, tau, P)
                    th1, v1 = kernel_plant._rk4(th, v, tau - P[3] * sign, 2.5e-4, P)
                    got = (th, 0.0) if stuck else kernel_plant._finish(
                        th, v, th1, v1, sign, tau, 2.5e-4, P)
                assert got == pytest.approx(want, abs=TOLERANCE)


@needs_numba
def test_a_block_sub_step_equals_the_plant_run_by_run_and_alone():
    # 13 runs (vector lanes and a remainder): friction or none, knee or none, at rest,
    # sliding, reversing, in an end stop, and one angle beyond the kernels' range
    rng = random.Random(6)
    base = load_scenario('subject1')
    controller = Controller('ntsm', {}, run_settings(base))
    plants, states = [], []
    for i in range(13 * 12):
        coulomb = (0.0, 0.4, 2.0)[i % 3]
        knee = base.plant.passive_knee if i % 2 else None
        plants.append(replace(base.plant, coulomb=coulomb, stiction=1.5 * coulomb,
                              passive_knee=knee))
        th = rng.choice([rng.uniform(-0.01, 2.1), 0.0, 2.0 * math.pi / 3.0 + 1e-3])
        th = 2.0e5 if i == 40 else th
        states.append((th, rng.choice([0.0, rng.uniform(-0.01, 0.01), rng.uniform(-3.0, 3.0)]),
                       rng.uniform(-30.0, 30.0)))
    P = np.stack([batch_kernel.pack(replace(base, plant=p), controller)[0] for p in plants])
    for first in range(0, len(plants), 13):
        block = slice(first, first + 13)
        got = _block_substep(P[block], states[block])
        for r, (plant, (th, v, tau)) in enumerate(zip(plants[block], states[block])):
            want = _make_substep(plant)(th, v, tau, 2.5e-4)
            assert got[r] == pytest.approx(want, abs=TOLERANCE, rel=1e-12)
            assert got[r] == _block_substep(P[first + r:first + r + 1], [(th, v, tau)])[0]
            # a run on its own takes the scalar path (simulate): the same bits
            assert got[r] == kernel_plant.substep_one(th, v, tau, 2.5e-4,
                                                      tuple(P[first + r].tolist()))


def _block_substep(P, states):
    """Return ``kernel_plant.substep_block`` of runs ``P`` from (theta, theta_dot, tau_ext)."""
    runs = len(states)
    theta, theta_dot, tau = (np.array(column, dtype=float) for column in zip(*states))
    limit = np.array([kernel_plant.angle_limit(P[r]) for r in range(runs)])
    knee = bool((P[:, 10] != 0.0).any())
    kernel_plant.substep_block(theta, theta_dot, tau, 2.5e-4, P, np.ascontiguousarray(P.T),
                               knee, limit, np.empty((kernel_plant.WORK, runs)))
    return list(zip(theta.tolist(), theta_dot.tolist()))


@needs_numba
@pytest.mark.parametrize('law', ['ntsm', 'pid', 'pi', 'pd', 'p'])
def test_the_compiled_law_equals_the_scalar_law(law):
    rng = random.Random(2)
    scenario = load_scenario('dummy')
    gains = {'lambda': 3.0, 'delta': 0.02} if law == 'ntsm' else {'kp': 80.0, 'ki': 40.0}
    controller = Controller(law, gains, {'current_limit': 2.0})
    C = batch_kernel.pack(scenario, controller)[2]
    integral = 0.0
    for k in range(400):
        inputs = (rng.uniform(0.0, 2.0), rng.uniform(-3.0, 3.0), rng.uniform(0.0, 2.0),
                  rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0))
        if k % 50 == 7:
            inputs = (math.nan,) + inputs[1:]
        want = controller.law.update(*inputs, 1e-3)
        u, u_raw, saturated, e_dot, integral = batch_kernel._law(*inputs, 1e-3, C, integral)
        assert (u, saturated) == pytest.approx((want.u, want.saturated), abs=TOLERANCE)
        assert u_raw == pytest.approx(want.u_raw, abs=TOLERANCE, nan_ok=True)
        assert e_dot == pytest.approx(want.e_dot, abs=TOLERANCE, nan_ok=True)


@needs_numba
def test_the_compiled_human_torque_equals_the_script():
    windows = (EffortWindow('assistive', 0.1, 0.6, 3.0, 0.1, 'tau_k'),
               EffortWindow('resistive', 0.3, 0.8, 2.0, 0.2, 'tau_d'))
    scenario = load_scenario('dummy')
    controller = Controller('ntsm')
    rng = random.Random(3)
    for relative_to in ('actuator', 'motion'):
        human = HumanTorque(windows=windows, relative_to=relative_to, constant=0.3,
                            amplitude=1.5, frequency=2.0, phase=0.2)
        _, _, _, H, W = batch_kernel.pack(replace(scenario, human=human), controller)
        for k in range(0, 1000, 3):
            t, v, tau_a = k * 1e-3, rng.uniform(-0.2, 0.2), rng.uniform(-30.0, 30.0)
            tau_k, tau_d = human.torque(t, 0.0, v, tau_a)
            got = batch_kernel._human(t, v, tau_a, H, W[None], 0, len(W), 0.0)
            assert got == pytest.approx(tau_k + tau_d, abs=TOLERANCE)


FALLBACK = """
import sys
{block}
from orthosis_sim.batch import Case, simulate_batch
from orthosis_sim.closed_loop import simulate
from orthosis_sim.scenario import load_scenario
one = simulate('subject1', 'ntsm', duration=0.5)
two = simulate_batch([Case(load_scenario('dummy'), 'pid', {{}}, 0.5)], ('e',))
print(repr(float(one.e[-1])), repr(float(two[0].e[-1])))
"""


@pytest.mark.parametrize('how', ['import', 'env'])
def test_without_numba_the_package_runs_and_says_so_once(how):
    env = {**os.environ, 'PYTHONPATH': str(REPO_ROOT)}
    block = "sys.modules['numba'] = None" if how == 'import' else ''
    if how == 'env':
        env[batch_kernel.ENV] = '0'
    done = subprocess.run([sys.executable, '-c', FALLBACK.format(block=block)], env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stderr.splitlines() if 'orthosis_ntsm:' in line]
    why = 'numba is not installed' if how == 'import' else 'ORTHOSIS_NUMBA=0'
    assert len(lines) == 1 and why in lines[0] and 'slower' in lines[0], done.stderr
    got = [float(x) for x in done.stdout.split()]
    want = [float(simulate('subject1', 'ntsm', duration=0.5, compiled=False).e[-1]),
            float(simulate('dummy', 'pid', duration=0.5, compiled=False).e[-1])]
    assert got == want


@needs_numba
def test_with_numba_the_compiled_loop_runs_silently(capsys):
    assert batch_kernel.enabled()
    simulate('dummy', duration=0.1)
    assert 'orthosis_ntsm:' not in capsys.readouterr().err


@needs_numba
@pytest.mark.parametrize('seed', [0, 1, 77, 2 ** 32 + 5])
def test_the_compiled_encoder_jitter_is_pythons_random_gauss_to_1e15(seed):
    # cos and sin of Box-Muller by fastmath's kernels: a few ulps, see kernel_noise
    rng = random.Random(seed)
    for count in (20001, 1000):
        want = np.array([rng.gauss(0.0, 0.3) for _ in range(count)])
        got = kernel_noise.gauss_table(seed, count, 0.3)
        np.testing.assert_allclose(got, want, rtol=1e-15, atol=0.0)
        assert np.mean(got == want) > 0.5
        rng.seed(seed)


@needs_numba
@pytest.mark.parametrize('period', [1e-3, 2.5e-3])
def test_the_compiled_human_noise_is_the_scripts_to_the_bit(period):
    human = HumanTorque(noise_std=0.4, noise_seed=9, noise_period=period)
    got = kernel_noise.human_table(human, 9001, 1e-3)
    assert got.tolist() == [human.noise(k * 1e-3) for k in range(9001)]
