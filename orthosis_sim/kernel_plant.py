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


from orthosis_sim import fastmath

try:
    import numba
except ImportError:
    numba = None


def _jit(function=None, inline='never'):
    """Compile ``function`` with numba when it is there (cached on disk), else leave it."""
    if function is None:
        return lambda f: _jit(f, inline)
    if numba is None:
        return function
    return numba.njit(cache=True, nogil=True, error_model='numpy', inline=inline)(function)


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


WORK = 11
"""Rows of the blocks' scratch ``work``: the stages' accelerations (0-3), then these."""
X, W, TH1, V1, SIGN, BASE, STUCK = 4, 5, 6, 7, 8, 9, 10


@_jit(inline='always')
def _torques(work, s, Q, knee, limit):
    """
    Write every run's ``_torque(x, w, base) / J`` into ``work[s]``, in SIMD lanes.

    ``knee``: some run of the block has a passive knee (else its terms are skipped).
    Returns how many runs had |x| beyond their ``limit`` (their entry is then wrong).
    """
    beyond = 0
    for r in range(work.shape[1]):
        th, v = work[X, r], work[W, r]
        tau = work[BASE, r] + Q[1, r] * fastmath.cos_kernel(th) - Q[2, r] * v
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
        work[s, r] = tau * Q[0, r]
        beyond += abs(th) > limit[r]
    return beyond


@_jit
def _redo(work, s, P, limit):
    """Recompute by ``_torque`` (C library outside the kernels' range) the runs beyond."""
    for r in range(work.shape[1]):
        th = work[X, r]
        if abs(th) > limit[r]:
            work[s, r] = _torque(th, work[W, r], work[BASE, r], P[r]) * P[r, 0]


@_jit(inline='always')
def rk4_block(th, v, h, P, Q, knee, limit, work):
    """
    ``_rk4`` of every run of a block from (th, v) with ``work[BASE]``, into TH1 and V1.

    Each stage of all runs is one vector loop. ``P`` runs x constants, ``Q`` its
    transpose (contiguous), ``limit`` each run's ``angle_limit``.
    """
    runs = th.shape[0]
    hh = 0.5 * h
    for s in range(4):
        if s == 0:
            for r in range(runs):
                work[X, r], work[W, r] = th[r], v[r]
        elif s == 1:
            for r in range(runs):
                work[X, r], work[W, r] = th[r] + hh * v[r], v[r] + hh * work[0, r]
        elif s == 2:
            for r in range(runs):
                work[X, r] = th[r] + hh * (v[r] + hh * work[0, r])
                work[W, r] = v[r] + hh * work[1, r]
        else:
            for r in range(runs):
                work[X, r] = th[r] + h * (v[r] + hh * work[1, r])
                work[W, r] = v[r] + h * work[2, r]
        if _torques(work, s, Q, knee, limit):
            _redo(work, s, P, limit)
    for r in range(runs):
        k1, k2, k3, k4 = work[0, r], work[1, r], work[2, r], work[3, r]
        v2 = v[r] + hh * k1
        v3 = v[r] + hh * k2
        v4 = v[r] + h * k3
        work[TH1, r] = th[r] + h * (v[r] + 2.0 * v2 + 2.0 * v3 + v4) / 6.0
        work[V1, r] = v[r] + h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0


@_jit
def _at_rest(theta, theta_dot, tau_ext, P, Q, work):
    """``_stick`` for the runs at rest (theta_dot == 0) that have friction."""
    for r in range(theta.shape[0]):
        if theta_dot[r] == 0.0 and Q[11, r] == 0.0:
            stuck, s = _stick(theta[r], 0.0, tau_ext[r], P[r])
            work[STUCK, r] = 1.0 if stuck else 0.0
            work[SIGN, r] = s
            work[BASE, r] = tau_ext[r] - Q[3, r] * s


@_jit
def _reversals(theta, theta_dot, tau_ext, h, P, Q, work):
    """Step the runs that :func:`substep_block`'s vector loop left: at rest, or reversing."""
    for r in range(theta.shape[0]):
        if _sliding(work, Q, r):
            continue
        if work[STUCK, r] != 0.0:
            theta_dot[r] = 0.0
        elif Q[11, r] != 0.0:
            theta[r], theta_dot[r] = work[TH1, r], work[V1, r]
        else:
            theta[r], theta_dot[r] = _finish(theta[r], theta_dot[r], work[TH1, r],
                                             work[V1, r], work[SIGN, r], tau_ext[r], h, P[r])


@_jit(inline='always')
def _sliding(work, Q, r):
    """Return True when run r's RK4 step stands: not stuck, and no velocity reversal."""
    return (((work[V1, r] * work[SIGN, r] >= 0.0) | (Q[11, r] != 0.0))
            & (work[STUCK, r] == 0.0))


VECTOR = 4
"""Runs from which a block takes the vector loops (an AVX2 register holds 4); fewer go one
at a time (:func:`substep_one`, the same operations with the state in registers: lower
latency, the same bits)."""


@_jit
def substep_one(th, v, tau_ext, h, P):
    """Return one run's sub-step from (th, v) by ``_stick``, ``_rk4`` and ``_finish``."""
    if P[11] != 0.0:
        return _rk4(th, v, tau_ext, h, P)
    stuck, sign = _stick(th, v, tau_ext, P)
    if stuck:
        return th, 0.0
    th1, v1 = _rk4(th, v, tau_ext - P[3] * sign, h, P)
    return _finish(th, v, th1, v1, sign, tau_ext, h, P)


@_jit(inline='always')
def substep_block(theta, theta_dot, tau_ext, h, P, Q, knee, limit, work):
    """
    Advance every run of a block one sub-step in place: ``plant``'s Karnopp sub-step.

    The common case (sliding, no reversal) in vector loops; a run at rest and a run whose
    velocity would cross zero go through ``_stick`` and ``_finish``, one run at a time.
    ``work`` is WORK x runs scratch.
    """
    runs = theta.shape[0]
    rest = 0
    for r in range(runs):
        v = theta_dot[r]
        smooth = Q[11, r] != 0.0
        s = 1.0 if v > 0.0 else -1.0
        s = 0.0 if smooth else s
        work[SIGN, r] = s
        work[BASE, r] = tau_ext[r] - Q[3, r] * s
        work[STUCK, r] = 0.0
        rest += (v == 0.0) & (not smooth)
    if rest:
        _at_rest(theta, theta_dot, tau_ext, P, Q, work)
    rk4_block(theta, theta_dot, h, P, Q, knee, limit, work)
    odd = 0
    for r in range(runs):
        ok = _sliding(work, Q, r)
        theta[r] = work[TH1, r] if ok else theta[r]
        theta_dot[r] = work[V1, r] if ok else theta_dot[r]
        odd += not ok
    if odd:
        _reversals(theta, theta_dot, tau_ext, h, P, Q, work)
