# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The seeded noise of a compiled run, drawn up front: the scalar generators' values, compiled.

The encoder jitter is ``random.Random(seed).gauss(0.0, std)`` period by period: the
uniforms come from numpy's legacy Mersenne Twister seeded with Python's key (Python's
``random()`` stream, as ``batch_world.gauss_sequence`` takes it), and Box-Muller is done
here with the C library's log and sqrt and ``fastmath``'s cos and sin in SIMD lanes: a
value is within 1e-15 relative of ``random.gauss``'s (2e-18 rad at the largest jitter
swept, 0.002 rad; test_compiled). It could change a run only by moving a reading across an
encoder count, which needs the jittered angle within that distance of a count boundary: a
chance of about 1e-14 per reading. The human noise is ``HumanTorque.noise(t)`` of each
period from the same per-block generators, to the bit. A process remembers the tables it
drew last (a tuning runs the same plants for every gain set).
"""

from __future__ import annotations

import math

import numpy as np
from orthosis_sim import fastmath
from orthosis_sim.human import _NOISE_BLOCK as NOISE_BLOCK
from orthosis_sim.human import HumanTorque
from orthosis_sim.kernel_plant import _jit
from orthosis_sim.scenario import Scenario

NOISE_KEPT = 64
"""Noise tables a process remembers: a tuning draws the same plants' for every gain set."""
_NOISE: dict[tuple, np.ndarray] = {}


@_jit
def _box_muller(u, sigma, out):
    """Write ``random.gauss(0.0, sigma)`` of the uniforms ``u`` (two per pair) into ``out``."""
    pairs = u.shape[0] // 2
    radius = np.empty(pairs)
    for j in range(pairs):   # the C library's log (no vector kernel of ours)
        radius[j] = math.sqrt(-2.0 * math.log(1.0 - u[2 * j + 1]))
    z = np.empty(2 * pairs)
    two_pi = 2.0 * math.pi
    for j in range(pairs):   # in SIMD lanes
        x2pi = u[2 * j] * two_pi
        z[2 * j] = fastmath.cos_kernel(x2pi) * radius[j]
        z[2 * j + 1] = fastmath.sin_kernel(x2pi) * radius[j]
    for i in range(out.shape[0]):
        out[i] = 0.0 + z[i] * sigma


def gauss_table(seed: int, count: int, sigma: float) -> np.ndarray:
    """Return ``[random.Random(seed).gauss(0.0, sigma) for _ in range(count)]``."""
    key = []
    while seed:
        key.append(seed & 0xFFFFFFFF)
        seed >>= 32
    u = np.random.RandomState(key or [0]).random_sample(2 * ((count + 1) // 2))
    out = np.empty(count)
    _box_muller(u, float(sigma), out)
    return out


@_jit
def _spread(samples, first, dt, period, std, out):
    """Write ``std * samples[index of period k]`` for t_k = k dt (``HumanTorque.noise``)."""
    for k in range(out.shape[0]):
        index = int(math.floor(k * dt / period + 1e-9))
        out[k] = std * samples[index - first]


def human_table(human: HumanTorque, count: int, dt: float) -> np.ndarray:
    """Return ``human.noise(k dt)`` for k < count."""
    last = int(math.floor((count - 1) * dt / human.noise_period + 1e-9)) if count else 0
    blocks = range(0, last // NOISE_BLOCK + 1)
    samples = np.concatenate([np.random.default_rng([human.noise_seed, b])
                              .standard_normal(NOISE_BLOCK) for b in blocks])
    out = np.empty(count)
    _spread(samples, 0, float(dt), float(human.noise_period), float(human.noise_std), out)
    return out


def _kept(key: tuple, draw) -> np.ndarray:
    """Return the table of ``key``, drawn by ``draw()`` the first time (read-only)."""
    table = _NOISE.get(key)
    if table is None:
        if len(_NOISE) >= NOISE_KEPT:
            _NOISE.clear()
        table = _NOISE[key] = draw()
        table.flags.writeable = False
    return table


def noise_tables(scenario: Scenario, n: int) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Return the encoder jitter and the human noise of periods 0..n (None: no noise)."""
    enc, human = scenario.encoder, scenario.human
    sensor = noise = None
    if enc.noise_std and not enc.ideal:
        sensor = _kept(('encoder', enc.seed, n, enc.noise_std),
                       lambda: gauss_table(enc.seed, n + 1, enc.noise_std))
    if human.noise_std != 0.0:
        dt = scenario.control_period
        noise = _kept(('human', human.noise_seed, human.noise_std, human.noise_period, n, dt),
                      lambda: human_table(human, n + 1, dt))
    return sensor, noise
