# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""Tests of the reference trajectory (paper section 4)."""

import math

import numpy as np
from orthosis_ntsm.core.reference import SinusoidReference
from orthosis_ntsm.errors import RangeOfMotionError
import pytest


def test_default_is_the_papers_sinusoid():
    ref = SinusoidReference()
    for t in (0.0, 0.7, 3.0):
        th, th_dot, th_ddot = ref.sample(t)
        assert th == pytest.approx(math.pi / 4 + math.pi / 6 * math.sin(t))
        assert th_dot == pytest.approx(math.pi / 6 * math.cos(t))
        assert th_ddot == pytest.approx(-math.pi / 6 * math.sin(t))


def assert_derivatives_consistent(ref, times, h: float = 1e-6) -> None:
    """Check theta_d_dot and theta_d_ddot against forward differences at ``times``."""
    for t in times:
        th0, v0, a0 = ref.sample(t)
        th1, v1, _ = ref.sample(t + h)
        assert (th1 - th0) / h == pytest.approx(v0, abs=1e-4)
        assert (v1 - v0) / h == pytest.approx(a0, abs=1e-3)


def test_smooth_start_begins_at_rest_and_derivatives_are_consistent():
    ref = SinusoidReference(smooth_start=2.0)
    assert ref.sample(0.0) == (math.pi / 4, 0.0, 0.0)
    assert_derivatives_consistent(ref, (0.3, 1.0, 1.7))
    assert ref.sample(5.0)[0] == pytest.approx(SinusoidReference().sample(5.0)[0])


@pytest.mark.parametrize('mean,amplitude', [(0.1, 0.2), (2.0, 0.2), (math.pi / 4, 1.0)])
def test_reference_leaving_range_of_motion_minus_margin_is_refused(mean, amplitude):
    with pytest.raises(RangeOfMotionError, match='range of motion'):
        SinusoidReference(mean=mean, amplitude=amplitude)


def test_sampled_reference_is_exact_on_its_grid_and_close_between():
    from orthosis_ntsm.core.reference import SampledReference

    exact = SinusoidReference()
    sampled = SampledReference(exact, 0.01)
    for t in (0.0, 0.01, 0.5, 2.0):
        assert sampled.sample(t) == pytest.approx(exact.sample(t), abs=1e-15)
    # A omega^3 h^3 / 6 with A = pi/6, omega = 1, h < 10 ms: the Taylor remainder bound
    bound = math.pi / 6 * 0.01 ** 3 / 6
    worst = max(abs(sampled.sample(t)[0] - exact.sample(t)[0])
                for t in np.arange(0.0, 7.0, 0.0013))
    assert 0.0 < worst <= bound
    with pytest.raises(ValueError, match='period'):
        SampledReference(exact, 0.0)


def test_multisine_stays_in_its_band_below_the_speed_limit_with_consistent_derivatives():
    from orthosis_ntsm.core.reference import MAX_REFERENCE_SPEED
    from orthosis_ntsm.core.reference import MultisineReference

    ref = MultisineReference(mean=1.0, amplitude=0.7, frequency=1.0, smooth_start=2.0)
    t = np.arange(0.0, 30.0, 1e-3)
    samples = np.array([ref.sample(x) for x in t])
    assert samples[0].tolist() == [1.0, 0.0, 0.0]
    assert np.max(np.abs(samples[:, 0] - 1.0)) == pytest.approx(0.7, rel=1e-3)
    assert np.max(np.abs(samples[:, 1])) == pytest.approx(ref.peak_speed, rel=1e-3)
    assert ref.peak_speed < MAX_REFERENCE_SPEED
    assert_derivatives_consistent(ref, (0.5, 3.3, 17.0))
    # Rich: five harmonics, so the speed takes many values at one angle.
    spectrum = np.abs(np.fft.rfft(samples[5000:5000 + 6283 * 4, 0] - 1.0))
    assert np.count_nonzero(spectrum > 0.05 * spectrum.max()) >= 5


def test_multisine_refuses_a_peak_speed_over_the_limit_and_a_bad_profile():
    from orthosis_ntsm.core.reference import make_reference
    from orthosis_ntsm.errors import ParameterError

    with pytest.raises(ParameterError, match='peak speed .* exceeds 2 rad/s'):
        make_reference({'profile': 'multisine', 'mean': 1.0, 'amplitude': 0.7,
                        'frequency': 2.0})
    with pytest.raises(RangeOfMotionError, match='range of motion'):
        make_reference({'profile': 'multisine', 'mean': 1.0, 'amplitude': 1.1})
    with pytest.raises(ParameterError, match='profile'):
        make_reference({'profile': 'chirp'})
    assert isinstance(make_reference({}), SinusoidReference)


def test_the_identification_multisine_passes_the_reference_guard_as_the_runner_sends_it():
    # Lock-step runner: setpoints every 10 ms, published 0.1 s ahead of the clock, arriving
    # one control period apart; the guard carries both to the clock by their Taylor terms.
    from orthosis_ntsm.core.reference import make_reference
    from orthosis_ntsm.core.safety_reference import check_reference_step
    from orthosis_ntsm.core.safety_reference import Seen
    from orthosis_sim.scenario import load_scenario

    ref = make_reference(load_scenario('identification').reference)
    lead, step, period = 0.1, 0.01, 1e-3
    previous = None
    for now in np.arange(0.0, 30.0, step):
        stamp = now + lead
        seen = Seen(stamp, ref.sample(stamp), now)
        if previous is not None:
            previous = previous._replace(now=now - period)
            assert check_reference_step(seen, previous, 2.0, period) is None, now
        previous = seen


@pytest.mark.parametrize('duration', [0.0, 0.5, 2.0])
def test_the_elementwise_quintic_ramp_equals_the_scalar_one_at_every_sample(duration):
    # MultisineReference checks its peak speed with the numpy twin of _smoothstep (which the
    # compiled loop compiles as written): the two must agree, ends and inside alike.
    from orthosis_ntsm.core.reference import _smoothstep
    from orthosis_ntsm.core.reference import _smoothstep_array
    t = np.concatenate([np.linspace(-0.5, 2.5, 601), [0.0, duration]])
    arrays = _smoothstep_array(t, duration)
    for i, x in enumerate(t):
        assert tuple(a[i] for a in arrays) == _smoothstep(float(x), duration), x
