# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The compiled plant of eq. (3) for ``batch_kernel``: one run's sub-step, and a block's.

``_torque``, ``_rk4``, ``_stick`` and ``_finish`` are ``plant._make_substep``'s torque,
RK4 step and stick-slip rules for one run, reading its packed constants ``P``
(``batch_kernel.PLANT``). :func:`rk4_block` steps the RK4 of a block of runs side by side
with their constants held column-wise (``Q = P.T``): each stage's torques of all runs in
one loop with no calls and no branches, so LLVM puts four runs in the lanes of an AVX2
register. Its cosine and exponentials are ``fastmath``'s kernels; a run whose angle leaves
the kernels' range has that torque recomputed by ``_torque``, which falls back to the C
library. Both paths do the same operations in the same order, so a run gives the same bits
alone and in any block; they follow the scalar plant to about an ulp per transcendental.
"""

from __future__ import annotations

import math

from orthosis_sim import fastmath

try:
    import numba
except ImportError:
    numba = None


def _jit(function):
    """Compile ``function`` with numba when it is there (cached on disk), else leave it."""
    if numba is None:
        return function
    return numba.njit(cache=True, nogil=True, error_model='numpy')(function)


@_jit
def _torque(th, v, base, P):
    """Net torque except Coulomb friction at (th, v); ``base`` = tau_ext - friction."""
    tau = base + P[1] * fastmath.cos(th) - P[2] * v
    if P[10] != 0.0:
        tau += (P[12] * fastmath.exp(-P[13] * th) - P[14] * fastmath.exp(P[15] * th)
                + P[16] * fastmath.exp(-P[17] * th) + P[18] - P[19] * v)
    if th < P[5]:
        stop = P[7] * (P[5] - th) - P[8] * v
        if stop > 0.0:
            tau += stop
    elif th > P[6]:
        stop = -P[7] * (th - P[6]) - P[8] * v
        if stop < 0.0:
            tau += stop
    return tau


@_jit
def _rk4(th, v, base, h, P):
    """One classical RK4 step of (th, v) with constant ``base`` torque."""
    inv_j = P[0]
    k1v = _torque(th, v, base, P) * inv_j
    hh = 0.5 * h
    v2 = v + hh * k1v
    k2v = _torque(th + hh * v, v2, base, P) * inv_j
    v3 = v + hh * k2v
    k3v = _torque(th + hh * v2, v3, base, P) * inv_j
    v4 = v + h * k3v
    k4v = _torque(th + h * v3, v4, base, P) * inv_j
    return (th + h * (v + 2.0 * v2 + 2.0 * v3 + v4) / 6.0,
            v + h * (k1v + 2.0 * k2v + 2.0 * k3v + k4v) / 6.0)


@_jit
def _stick(th, v, tau_ext, P):
    """Return a sub-step's start: (stuck at rest, friction sign), as the plant decides them."""
    if v == 0.0:
        net = _torque(th, 0.0, tau_ext, P)
        if -P[4] <= net <= P[4]:
            return True, 0.0
        return False, 1.0 if net > 0.0 else -1.0
    return False, 1.0 if v > 0.0 else -1.0


@_jit
def _finish(th, v, th1, v1, sign, tau_ext, h, P):
    """Return a sub-step's end after its RK4 step (th1, v1): the plant's reversal rules."""
    if v1 * sign >= 0.0:
        return th1, v1
    if v == 0.0:
        return th, 0.0
    ks, stiction = P[3], P[4]
    frac = v / (v - v1)
    thc, _ = _rk4(th, v, tau_ext - ks * sign, h * frac, P)
    net = _torque(thc, 0.0, tau_ext, P)
    if -stiction <= net <= stiction:
        return thc, 0.0
    sign = 1.0 if net > 0.0 else -1.0
    th2, v2 = _rk4(thc, 0.0, tau_ext - ks * sign, h * (1.0 - frac), P)
    if v2 * sign < 0.0:
        return th2, 0.0
    return th2, v2


@_jit
def angle_limit(P):
    """Return the |angle| up to which a run's torque may take the kernels (no C library)."""
    limit = fastmath.COS_LIMIT
    if P[10] != 0.0:
        for b in (P[13], P[15], P[17]):
            if b != 0.0:
                limit = min(limit, fastmath.EXP_LIMIT / abs(b))
    return limit


@_jit
def _torques(x, w, base, Q, knee, limit, out):
    """
    Write every run's ``_torque(x, w, base) / J`` into ``out``, in SIMD lanes.

    ``knee``: some run of the block has a passive knee (else its terms are skipped).
    Returns how many runs had |x| beyond their ``limit`` (their entry is then wrong).
    """
    beyond = 0
    for r in range(x.shape[0]):
        th, v = x[r], w[r]
        tau = base[r] + Q[1, r] * fastmath.cos_kernel(th) - Q[2, r] * v
        if knee:
            passive = (Q[12, r] * fastmath.exp_kernel(-Q[13, r] * th)
                       - Q[14, r] * fastmath.exp_kernel(Q[15, r] * th)
                       + Q[16, r] * fastmath.exp_kernel(-Q[17, r] * th) + Q[18, r]
                       - Q[19, r] * v)
            tau = tau + passive if Q[10, r] != 0.0 else tau
        low = Q[7, r] * (Q[5, r] - th) - Q[8, r] * v
        high = -Q[7, r] * (th - Q[6, r]) - Q[8, r] * v
        tau = tau + low if (th < Q[5, r]) & (low > 0.0) else tau
        tau = tau + high if (th > Q[6, r]) & (high < 0.0) else tau
        out[r] = tau * Q[0, r]
        beyond += abs(th) > limit[r]
    return beyond


@_jit
def _redo(x, w, base, P, limit, out):
    """Recompute by ``_torque`` (C library outside the kernels' range) the runs beyond."""
    for r in range(x.shape[0]):
        if abs(x[r]) > limit[r]:
            out[r] = _torque(x[r], w[r], base[r], P[r]) * P[r, 0]


@_jit
def rk4_block(th, v, base, h, P, Q, knee, limit, kv, x, w, out_th, out_v):
    """
    ``_rk4`` of every run of a block, each stage of all runs in one vector loop.

    ``P`` runs x constants, ``Q`` its transpose (contiguous), ``limit`` each run's
    ``angle_limit``; ``kv`` (4 x runs), ``x`` and ``w`` are scratch.
    """
    runs = th.shape[0]
    hh = 0.5 * h
    for s in range(4):
        if s == 0:
            for r in range(runs):
                x[r], w[r] = th[r], v[r]
        elif s == 1:
            for r in range(runs):
                x[r], w[r] = th[r] + hh * v[r], v[r] + hh * kv[0, r]
        elif s == 2:
            for r in range(runs):
                x[r], w[r] = th[r] + hh * (v[r] + hh * kv[0, r]), v[r] + hh * kv[1, r]
        else:
            for r in range(runs):
                x[r], w[r] = th[r] + h * (v[r] + hh * kv[1, r]), v[r] + h * kv[2, r]
        if _torques(x, w, base, Q, knee, limit, kv[s]):
            _redo(x, w, base, P, limit, kv[s])
    for r in range(runs):
        v2 = v[r] + hh * kv[0, r]
        v3 = v[r] + hh * kv[1, r]
        v4 = v[r] + h * kv[2, r]
        out_th[r] = th[r] + h * (v[r] + 2.0 * v2 + 2.0 * v3 + v4) / 6.0
        out_v[r] = v[r] + h * (kv[0, r] + 2.0 * kv[1, r] + 2.0 * kv[2, r] + kv[3, r]) / 6.0
