# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The batch simulator equals the scalar loop run by run, and each batch piece its scalar one.

Two engines: the numpy arrays (no numba) do every operation of the scalar code in its
order and equal it to the bit; the compiled loop (numba) does the same operations in the
same order without fast-math flags, and is held to 1e-9 rad and 1e-9 A: its cosines,
sines and exponentials are ``fastmath``'s polynomial kernels, within 1-2 ulp of the C
library's that Python calls (test_fastmath), and its encoder jitter is within 1e-15
relative of random.gauss's, so a few last bits per period differ; the closed loop is
stable, so such a difference stays at rounding level (1e-14 rad over a 20 s sweep run).
What would break the tolerance is an encoder count or a stick-slip branch taken
differently, a real divergence. A compiled run equals itself alone and in any batch, to
the bit.
"""

from dataclasses import replace
import math
import random

import numpy as np
from orthosis_ntsm.core.batch_control import BatchController
from orthosis_ntsm.core.controllers import Controller
from orthosis_sim import batch_plant
from orthosis_sim.batch import Case
from orthosis_sim.batch import simulate_batch
from orthosis_sim.batch_plant import PlantArrays
from orthosis_sim.batch_world import exact_tanh
from orthosis_sim.batch_world import gauss_sequence
from orthosis_sim.batch_world import HumanArrays
from orthosis_sim.batch_world import raised_cosine_envelopes
from orthosis_sim.batch_world import SensorArrays
from orthosis_sim.batch_world import TANH_ONE
from orthosis_sim.closed_loop import SERIES
from orthosis_sim.closed_loop import simulate
from orthosis_sim.human import EffortWindow
from orthosis_sim.human import HumanTorque
from orthosis_sim.human import raised_cosine_envelope
from orthosis_sim.plant import Plant
from orthosis_sim.scenario import load_scenario
from orthosis_sim.sensor import SensorConfig
import pytest

LAWS = ('ntsm', 'pid', 'pi', 'pd', 'p')


def _varied_cases(count: int, seed: int = 7, duration: float = 1.5) -> list[Case]:
    """Return ``count`` cases spread over scenarios, laws, plants, noise and settings."""
    rng = random.Random(seed)
    bases = [load_scenario(name) for name in ('dummy', 'subject1', 'subject2')]
    cases = []
    for i in range(count):
        base = bases[i % len(bases)]
        law = LAWS[i % len(LAWS)]
        coulomb = 0.0 if i % 7 == 3 else rng.uniform(0.2, 1.0)
        plant = replace(base.plant, inertia=base.plant.inertia * rng.uniform(0.7, 1.3),
                        coulomb=coulomb, stiction=coulomb * rng.uniform(1.0, 2.0),
                        viscous=rng.uniform(0.0, 0.5))
        windows = (EffortWindow('assistive', 0.2, 0.9, rng.uniform(0.0, 6.0), 0.2, 'tau_k'),
                   EffortWindow('resistive', 0.5, 1.3, rng.uniform(0.0, 6.0), 0.0, 'tau_d'))
        human = HumanTorque(windows=windows[:i % 3], constant=rng.uniform(-1.0, 1.0),
                            relative_to=rng.choice(['actuator', 'motion']),
                            amplitude=rng.choice([0.0, 2.0]), frequency=3.0, phase=0.3,
                            noise_std=rng.choice([0.0, 0.5]), noise_seed=i)
        encoder = SensorConfig(placement=rng.choice(['motor', 'joint']),
                               counts_per_rev=rng.choice([0, 512, 2048]),
                               noise_std=rng.choice([0.0, 1e-3]), seed=i + 1,
                               driver_velocity=rng.choice(['difference', 'none']),
                               velocity_window=rng.choice([1, 4]), ideal=i % 9 == 5)
        reference = {**base.reference, 'amplitude': rng.choice([math.pi / 6.0, 0.4])}
        scenario = replace(base, plant=plant, human=human, encoder=encoder,
                           reference=reference, filter_cutoff_hz=rng.choice([0.0, 100.0]),
                           current_limit=rng.choice([2.0, 8.0]),
                           initial_theta=rng.choice([base.initial_theta, 0.001]),
                           initial_theta_dot=rng.choice([base.initial_theta_dot, 0.0, -3.0]))
        gains = ({'lambda': rng.uniform(0.5, 3.0), 'delta': rng.uniform(0.01, 0.2)}
                 if law == 'ntsm' else {'kp': rng.uniform(5.0, 60.0)})
        settings = [None, {'estimate_velocity': False},
                    {'velocity_estimator': 'levant'},
                    {'velocity_estimator': 'difference', 'velocity_cutoff_hz': 50.0},
                    {'observer_bandwidth_hz': 8.0}][i % 5 if i % 3 else (i // 3) % 5]
        cases.append(Case(scenario, law, gains, duration, settings))
    return cases


TOLERANCE = 1e-9
"""rad, rad/s and A: the compiled loop against the scalar one (see the module's text)."""


@pytest.fixture(scope='module')
def varied():
    cases = _varied_cases(30)
    alone = [simulate(c.scenario, c.law, c.gains, c.duration, c.settings, compiled=False)
             for c in cases]
    return cases, simulate_batch(cases, SERIES, compiled=False), alone


@pytest.fixture(scope='module')
def compiled(varied):
    cases, _, alone = varied
    return cases, simulate_batch(cases, SERIES), alone


def test_every_run_equals_the_scalar_loop_to_the_bit(varied):
    for case, result, alone in zip(*varied):
        for name in SERIES:
            assert np.array_equal(alone.series[name], result.series[name]), \
                (case.scenario.name, case.law, name)
        assert alone.gains == result.gains


def test_every_compiled_run_equals_the_scalar_loop_to_1e9(compiled):
    for case, result, alone in zip(*compiled):
        for name in SERIES:
            np.testing.assert_allclose(result.series[name], alone.series[name], rtol=0.0,
                                       atol=TOLERANCE, err_msg=f'{case.law} {name}')
        assert alone.gains == result.gains


@pytest.mark.parametrize('engine', ['varied', 'compiled'])
def test_every_metric_equals_the_scalar_loop_to_1e9_relative(engine, request):
    for case, result, alone in zip(*request.getfixturevalue(engine)):
        assert _close(result.metrics(), alone.metrics()), (case.scenario.name, case.law)


def _close(got, want) -> bool:
    """Return True when every float agrees to 1e-9 relative (NaN with NaN), the rest exactly."""
    if isinstance(want, dict):
        return set(got) == set(want) and all(_close(got[k], want[k]) for k in want)
    if isinstance(want, list):
        return len(got) == len(want) and all(map(_close, got, want))
    if isinstance(want, float):
        return got == pytest.approx(want, rel=1e-9, nan_ok=True)
    return got == want


def test_the_cases_exercise_every_branch(varied):
    cases, results, _ = varied
    # stick-slip: some runs stand still (theta_dot exactly 0) for a while; end stops and the
    # current limit are reached; so the equality above covers those branches
    assert any(np.count_nonzero(r.theta_dot == 0.0) > 5 for r in results)
    assert any((r.theta < 0.0).any() for r in results)
    assert any(r.saturated.any() for r in results)
    assert {c.law for c in cases} == set(LAWS)


@pytest.mark.parametrize('engine', [False, None])
def test_a_run_does_not_depend_on_its_batch_mates(engine):
    cases = _varied_cases(12, seed=3)
    together = simulate_batch(cases, ('e',), compiled=engine)
    alone = simulate_batch(cases[10:11], ('e',), compiled=engine)
    assert np.array_equal(together[10].e, alone[0].e)


def test_cases_of_different_lengths_come_back_in_order():
    dummy = load_scenario('dummy')
    cases = [Case(dummy, 'ntsm', {}, 0.3), Case(dummy, 'pid', {}, 0.2),
             Case(dummy, 'ntsm', {}, 0.3)]
    results = simulate_batch(cases)
    assert [len(r.t) for r in results] == [300, 200, 300]
    assert [r.law for r in results] == ['ntsm', 'pid', 'ntsm']


def test_batch_plant_equals_plant_step_from_any_state():
    rng = random.Random(11)
    scenario = load_scenario('subject1')
    params = [replace(scenario.plant, coulomb=c, stiction=c * 1.5)
              for c in (0.0, 0.5, 1.0, 2.0)] * 50
    states = [(rng.choice([rng.uniform(-0.01, 2.1), 0.0, 2.0 * math.pi / 3.0 + 1e-3]),
               rng.choice([0.0, rng.uniform(-0.01, 0.01), rng.uniform(-3.0, 3.0)]),
               rng.uniform(-8.0, 8.0), rng.uniform(-5.0, 5.0)) for _ in params]
    arrays = PlantArrays.of(params)
    th, v, i, tau = (np.array(col) for col in zip(*states))
    got_th, got_v = batch_plant.step(arrays, th, v, i, tau, 1e-3, 4)
    for r, (p, (th0, v0, i0, tau0)) in enumerate(zip(params, states)):
        assert Plant(p, 4).step(th0, v0, i0, tau0, 1e-3) == (got_th[r], got_v[r])


def test_envelopes_equal_the_scalar_envelope():
    start, end = np.array([1.0, 1.0, 2.0, 0.0]), np.array([3.0, 3.0, 2.5, 9.0])
    ramp = np.array([0.5, 0.0, 0.25, 1.0])
    for t in np.linspace(0.0, 4.0, 401):
        got = raised_cosine_envelopes(float(t), start, end, ramp)
        want = [raised_cosine_envelope(float(t), a, b, c) for a, b, c in zip(start, end, ramp)]
        assert got.tolist() == want


@pytest.mark.parametrize('seed', [0, 1, 77, 2 ** 32 + 5])
def test_gauss_sequence_is_pythons_random_gauss(seed):
    rng = random.Random(seed)
    want = [rng.gauss(0.0, 0.3) for _ in range(1001)]
    assert gauss_sequence(seed, 1001, 0.3).tolist() == want


def test_human_arrays_equal_human_torque():
    windows = (EffortWindow('assistive', 0.1, 0.6, 3.0, 0.1, 'tau_k'),
               EffortWindow('resistive', 0.3, 0.8, 2.0, 0.2, 'tau_d'),
               EffortWindow('resistive', 0.2, 0.5, 1.0, 0.0, 'tau_k'))
    humans = [HumanTorque(windows=windows[:k], constant=0.5 * k, amplitude=float(k),
                          relative_to=('actuator', 'motion')[k % 2], frequency=2.0,
                          noise_std=0.1 * k, noise_seed=k) for k in range(4)]
    times = np.arange(9001) * 1e-3
    arrays = HumanArrays(humans, times)
    rng = random.Random(5)
    for k in list(range(0, 1001, 7)) + [4095, 4096, 4097, 9000]:
        v = np.array([rng.uniform(-1.0, 1.0) for _ in humans])
        tau_a = np.array([rng.uniform(-2.0, 2.0) for _ in humans])
        got = arrays.torque(k, k * 1e-3, v, tau_a)
        for r, human in enumerate(humans):
            tau_k, tau_d = human.torque(k * 1e-3, 0.0, float(v[r]), float(tau_a[r]))
            assert got[r] == tau_k + tau_d


def test_sensor_arrays_equal_sensor():
    configs = [SensorConfig('joint', 0, 0.0, 1), SensorConfig('motor', 2048, 0.0, 2),
               SensorConfig('joint', 1024, 1e-3, 3, 'none'), SensorConfig('joint', 0, 1e-2, 4),
               SensorConfig('motor', 512, 1e-3, 5, 'difference', 1),
               SensorConfig(ideal=True)]
    scenarios = [replace(load_scenario('dummy'), encoder=c) for c in configs]
    sensors = [s.make_sensor() for s in scenarios]
    arrays = SensorArrays(scenarios, 50)
    for k in range(50):
        theta = np.linspace(0.1, 1.9, len(configs)) + 1e-3 * k * k
        theta_dot = np.full(len(configs), 2e-3 * k)
        position, velocity = arrays.read(k, theta, theta_dot)
        for r, sensor in enumerate(sensors):
            want = sensor.read(float(theta[r]), float(theta_dot[r]))
            assert position[r] == want.position
            assert (np.isnan(velocity[r]) if want.velocity is None
                    else velocity[r] == want.velocity)


def test_batch_controller_equals_controller():
    specs = [(law, gains, settings) for law in LAWS
             for gains in ({}, {'kp': 80.0, 'ki': 40.0} if law != 'ntsm' else {'lambda': 3.0})
             for settings in ({}, {'velocity_estimator': 'levant', 'filter_cutoff_hz': 0.0},
                              {'velocity_estimator': 'difference'},
                              {'estimate_velocity': False})]
    scalar = [Controller(law, gains, {'current_limit': 2.0, **settings})
              for law, gains, settings in specs]
    batch = BatchController([Controller(law, gains, {'current_limit': 2.0, **settings})
                             for law, gains, settings in specs])
    rng = random.Random(9)
    for k in range(300):
        position = np.array([0.8 + 0.3 * math.sin(0.01 * k + r) for r in range(len(specs))])
        velocity = np.array([rng.uniform(-2.0, 2.0) for _ in specs])
        ref = (0.8 + rng.uniform(-0.1, 0.1), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0))
        u, u_raw, saturated, _ = batch.step(position, velocity, *ref, 1e-3)
        for r, controller in enumerate(scalar):
            out = controller.step(float(position[r]), float(velocity[r]), *ref, 1e-3)
            assert (out.u, out.u_raw, out.saturated) == (u[r], u_raw[r], saturated[r])


@pytest.mark.parametrize('laws', [('ntsm',), ('pid', 'pi', 'pd', 'p')])
def test_batches_of_one_law_family_equal_simulate_to_the_bit(laws):
    # a sweep batches the NTSM runs apart from the PID family's: the law's fast paths
    cases = [c for c in _varied_cases(40, seed=5, duration=0.8) if c.law in laws]
    for case, result in zip(cases, simulate_batch(cases, SERIES, compiled=False)):
        alone = simulate(case.scenario, case.law, case.gains, case.duration, case.settings,
                         compiled=False)
        for name in SERIES:
            assert np.array_equal(alone.series[name], result.series[name]), (case.law, name)


def test_runs_with_and_without_a_knee_interleaved_equal_plant_step():
    # the runs of a batch come sorted by knee; interleaved ones take the masked operations
    params = [load_scenario(name).plant for name in ('subject1', 'dummy')] * 20
    arrays = PlantArrays.of(params)
    th, v = np.linspace(0.2, 1.8, len(params)), np.linspace(-2.0, 2.0, len(params)) + 1e-3
    i, tau = np.full(len(params), 1.5), np.full(len(params), -0.5)
    got_th, got_v = batch_plant.step(arrays, th, v, i, tau, 1e-3, 4)
    for r, p in enumerate(params):
        assert Plant(p, 4).step(float(th[r]), float(v[r]), 1.5, -0.5, 1e-3) == \
            (got_th[r], got_v[r])


def test_exact_tanh_is_math_tanh_on_both_sides_of_its_cut():
    # beyond TANH_ONE the batch takes +-1.0 without calling math.tanh: the libm must agree
    cut = np.nextafter(TANH_ONE, 0.0)
    x = np.array([0.0, -0.0, 1e-300, 0.3, -2.5, 19.0, 19.1, 21.9, cut, TANH_ONE, 22.5, 1e300,
                  -cut, -TANH_ONE, -40.0, math.inf, -math.inf, math.nan])
    x = np.concatenate([x, np.linspace(-30.0, 30.0, 6001)])
    got = exact_tanh(x)
    want = [math.tanh(v) for v in x.tolist()]
    assert all(g == w or (math.isnan(g) and math.isnan(w)) for g, w in zip(got, want))
    assert np.array_equal(np.signbit(got), np.signbit(want))


@pytest.mark.parametrize('relative_to', [('actuator',), ('motion',), ('actuator', 'motion')])
def test_human_arrays_equal_human_torque_with_every_run_in_its_windows(relative_to):
    # the same windows for every run (a sweep's draws): the plateau is taken without envelopes
    windows = (EffortWindow('assistive', 0.1, 0.6, 3.0, 0.1, 'tau_k'),
               EffortWindow('resistive', 0.3, 0.8, 2.0, 0.0, 'tau_d'))
    humans = [HumanTorque(windows=(windows[0], replace(windows[1], channel=channel)),
                          relative_to=relative_to[k % len(relative_to)], constant=0.1 * k)
              for k, channel in enumerate(['tau_d', 'tau_k', 'tau_d', 'tau_d'])]
    arrays = HumanArrays(humans, np.arange(1001) * 1e-3)
    rng = random.Random(8)
    for k in range(0, 1001, 3):
        v = np.array([rng.uniform(-0.2, 0.2) for _ in humans])
        tau_a = np.array([rng.uniform(-30.0, 30.0) for _ in humans])
        got = arrays.torque(k, k * 1e-3, v, tau_a)
        for r, human in enumerate(humans):
            tau_k, tau_d = human.torque(k * 1e-3, 0.0, float(v[r]), float(tau_a[r]))
            assert got[r] == tau_k + tau_d, (k, r)
