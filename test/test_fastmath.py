# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
``orthosis_sim.fastmath``'s exp, cos and sin kernels against the C library's, over their ranges.

The compiled plant takes them for the cosine of the knee angle and the passive knee's
exponentials. They are held to 1 ulp of ``math.exp`` and ``math.cos`` (2 ulp for cos far
from 0, where the reduction by pi/2 rounds once more), about 2.2e-16 relative: a few of
the plant's 64 transcendentals per period then differ from the scalar plant's in the last
bit, a difference the stable closed loop keeps at rounding level (test_compiled holds the
whole run to 1e-9 rad and 1e-9 A). In a loop over runs they vectorise and give the same
bits as called one at a time, so a run does not depend on its batch mates.
"""

import math
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
from orthosis_sim import fastmath
import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
needs_numba = pytest.mark.skipif(fastmath.numba is None, reason='numba not installed')

if fastmath.numba is not None:
    @fastmath.numba.njit(error_model='numpy')
    def _lanes(kind, x, out):
        for i in range(x.shape[0]):
            value = fastmath.exp_kernel(x[i]) if kind == 0 else fastmath.cos_kernel(x[i])
            out[i] = fastmath.sin_kernel(x[i]) if kind == 2 else value


def _ulps(got: np.ndarray, want: np.ndarray) -> int:
    """Return the largest distance in units in the last place (same-sign values)."""
    assert np.array_equal(np.signbit(got), np.signbit(want)) or np.all(want[np.signbit(
        got) != np.signbit(want)] == 0.0)
    return int(np.max(np.abs(got.view(np.int64) - want.view(np.int64))))


def _sample(low: float, high: float, count: int = 100_000) -> np.ndarray:
    rng = np.random.default_rng(int(abs(low) * 7 + high))
    return np.concatenate([rng.uniform(low, high, count), np.linspace(low, high, 2001)])


@needs_numba
@pytest.mark.parametrize('low, high, ulps', [(-0.5, 0.5, 1), (-25.0, 25.0, 1),
                                             (-fastmath.EXP_LIMIT, fastmath.EXP_LIMIT, 1)])
def test_the_exp_kernel_is_within_an_ulp_of_the_c_library(low, high, ulps):
    x = _sample(low, high)
    got = np.empty_like(x)
    _lanes(0, x, got)
    want = np.array([math.exp(v) for v in x.tolist()])
    assert _ulps(got, want) <= ulps
    assert np.max(np.abs(got - want) / want) < 2.3e-16


@needs_numba
@pytest.mark.parametrize('kind', [1, 2])
@pytest.mark.parametrize('low, high, ulps', [(-0.1, 2.7, 1), (-7.0, 7.0, 1), (0.0, 250.0, 1),
                                             (-fastmath.COS_LIMIT, fastmath.COS_LIMIT, 2)])
def test_the_cos_and_sin_kernels_are_within_an_ulp_of_the_c_library(kind, low, high, ulps):
    # the knee's range of motion is 0-2.09 rad, the multisine's arguments up to ~250 rad;
    # beyond, every quadrant of the reduction
    reference = math.cos if kind == 1 else math.sin
    x = _sample(low, high)
    x = x[np.abs(np.cos(x) if kind == 1 else np.sin(x)) > 1e-3]   # near a zero: see below
    got = np.empty_like(x)
    _lanes(kind, x, got)
    want = np.array([reference(v) for v in x.tolist()])
    assert _ulps(got, want) <= ulps
    assert np.max(np.abs(got - want) / np.abs(want)) < 1e-15


@needs_numba
def test_the_cos_kernel_is_accurate_in_absolute_terms_near_its_zeros():
    x = np.concatenate([k * math.pi / 2.0 + np.linspace(-1e-6, 1e-6, 201)
                        for k in range(-9, 10, 2)])
    got = np.empty_like(x)
    _lanes(1, x, got)
    want = np.array([math.cos(v) for v in x.tolist()])
    assert np.max(np.abs(got - want)) < 1e-21   # an ulp of 1e-6 is 2.1e-22


@needs_numba
def test_vector_lanes_give_the_bits_of_one_call_at_a_time():
    x = _sample(-3.0, 3.0, 1003)
    for kind, scalar in enumerate((fastmath.exp, fastmath.cos, fastmath.sin)):
        got = np.empty_like(x)
        _lanes(kind, x, got)
        one = np.array([scalar(v) for v in x.tolist()])
        assert np.array_equal(got, one)


PLAIN = """
import sys
sys.modules['numba'] = None
from orthosis_sim import fastmath
functions = (fastmath.exp, fastmath.cos, fastmath.sin)
print(' '.join(repr(f(x / 7.0)) for x in range(-30, 31) for f in functions))
"""


@needs_numba
def test_without_numba_the_kernels_are_the_same_code_in_python():
    done = subprocess.run([sys.executable, '-c', PLAIN], capture_output=True, text=True,
                          timeout=60, env={**os.environ, 'PYTHONPATH': str(REPO_ROOT)})
    assert done.returncode == 0, done.stderr
    want = [f(x / 7.0) for x in range(-30, 31)
            for f in (fastmath.exp, fastmath.cos, fastmath.sin)]
    assert [float(v) for v in done.stdout.split()] == want


@needs_numba
def test_beyond_their_range_exp_and_cos_are_the_c_library():
    for x in (-800.0, 705.0, 709.7, -745.0, math.inf, -math.inf):
        assert fastmath.exp(x) == math.exp(x) if x < 709.8 else True
    assert fastmath.exp(-math.inf) == 0.0 and fastmath.exp(math.inf) == math.inf
    for x in (2e5, -3.3e7, 1e300):
        assert fastmath.cos(x) == math.cos(x) and fastmath.sin(x) == math.sin(x)
    assert math.isnan(fastmath.exp(math.nan)) and math.isnan(fastmath.cos(math.nan))
    assert math.isnan(fastmath.cos(math.inf))
