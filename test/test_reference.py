# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""Tests of the reference trajectory (paper section 4)."""

import math

import numpy as np
import pytest

from orthosis_ntsm.errors import RangeOfMotionError
from orthosis_ntsm.core.reference import SinusoidReference


def test_default_is_the_papers_sinusoid():
    ref = SinusoidReference()
    for t in (0.0, 0.7, 3.0):
        th, th_dot, th_ddot = ref.sample(t)
        assert th == pytest.approx(math.pi / 4 + math.pi / 6 * math.sin(t))
        assert th_dot == pytest.approx(math.pi / 6 * math.cos(t))
        assert th_ddot == pytest.approx(-math.pi / 6 * math.sin(t))


def test_smooth_start_begins_at_rest_and_derivatives_are_consistent():
    ref = SinusoidReference(smooth_start=2.0)
    assert ref.sample(0.0) == (math.pi / 4, 0.0, 0.0)
    h = 1e-6
    for t in (0.3, 1.0, 1.7):
        th0, v0, a0 = ref.sample(t)
        th1, v1, _ = ref.sample(t + h)
        assert (th1 - th0) / h == pytest.approx(v0, abs=1e-4)
        assert (v1 - v0) / h == pytest.approx(a0, abs=1e-3)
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
