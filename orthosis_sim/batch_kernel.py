# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The offline closed loop of one run as one compiled function (numba), for speed.

``closed_loop.simulate`` and ``batch.simulate_batch`` hand a run to :func:`run` when numba
is installed: the sensor (quantisation, jitter, the drive's window velocity), the angle
filter, the velocity estimator (observer, Levant differentiator, difference), the NTSM and
PID laws with the current limit, the plant of eq. (3) with stick-slip friction, end stops
and the passive knee, and the human torque script, stepped period by period in compiled
code, a block of runs side by side (the plant's sub-steps in SIMD lanes,
``kernel_plant``). Every operation is the scalar Python code's, in its order, with no
fast-math flags; the plant's cosine and exponentials, the NTSM law's cosine and the
references' sines and cosines are ``fastmath``'s kernels (within 1-2 ulp of the C
library's), and the seeded noise is drawn up front (``kernel_noise``). So a run follows
the scalar loop to rounding: test_batch and test_compiled hold it to 1e-9 rad and 1e-9 A,
and the 20 s runs of the robustness sweep stay within 1e-14 rad and 1e-13 A of it
(doc/sweeps.md). A run gives the same bits alone and in any block.

The scalar Python core stays the reference: the controller node runs it, and without
numba (or with ``ORTHOSIS_NUMBA=0``) the offline tools run on it too, slower, and say so
once on stderr. The compiled code is cached on disk (numba's ``cache=True``), so only the
first use on a machine compiles.
"""

from __future__ import annotations

import ctypes
import math
import os
import sys
from typing import Sequence

import numpy as np

try:
    import numba
except ImportError:  # the offline tools then run on the scalar and numpy paths
    numba = None

from orthosis_ntsm.core.controllers import Controller
from orthosis_ntsm.core.law import NtsmLaw
from orthosis_ntsm.core.params import NTSM_PARAMS
from orthosis_ntsm.core.reference import _smoothstep as reference_smoothstep
from orthosis_ntsm.core.reference import MultisineReference
from orthosis_ntsm.core.reference import SampledReference
from orthosis_ntsm.core.velocity import DisturbanceObserver
from orthosis_ntsm.core.velocity import LevantDifferentiator
from orthosis_sim import fastmath
from orthosis_sim.human import raised_cosine_envelope
from orthosis_sim.kernel_noise import noise_tables
from orthosis_sim.kernel_plant import angle_limit
from orthosis_sim.kernel_plant import substep_block
from orthosis_sim.kernel_plant import substep_one
from orthosis_sim.kernel_plant import VECTOR
from orthosis_sim.kernel_plant import WORK
from orthosis_sim.scenario import Scenario

ENV = 'ORTHOSIS_NUMBA'
"""Set to 0 to run the offline tools without the compiled loop."""
_said = False

# Layout of the packed constants (float64 vectors), shared with closed_loop's packing.
PLANT = ('inv_j', 'mgl', 'kv', 'ks', 'stiction', 'low', 'high', 'k_stop', 'c_stop',
         'torque_constant', 'has_knee', 'smooth', 'a1', 'b1', 'a2', 'b2', 'a3', 'b3', 'a0',
         'c_knee')
SENSOR = ('ideal', 'resolution', 'noisy', 'has_velocity', 'window', 'period')
CONTROL = ('a', 'estimator', 'raw_angle', 'estimate_velocity', 'limit', 'e0', 'e1', 'e2',
           'e3', 'ntsm', 'alpha_s', 'gamma_s', 'alpha_r', 'beta_r', 'gamma_r', 'a0', 'a1',
           'a2', 'kappa', 'lambda', 'delta', 'inv_as_gs', 'two_minus_gs', 'kp', 'ki', 'kd',
           'law_angle')
"""e0..e3: the estimator's constants (difference: a; levant: k0, k1, k2; observer and
kalman: input gain, k0, k1, k2). ``estimator``: 0 observer or kalman, 1 levant, 2
difference. ``law_angle``: the law reads the estimator's angle (kalman) when it reads the
estimate. ``delta``: the boundary layer in force (at least the sensor's)."""
HUMAN = ('has_windows', 'on_actuator', 'torque_scale', 'velocity_scale', 'constant',
         'amplitude', 'frequency', 'phase', 'noisy')
OUT = ('theta', 'theta_dot', 'position', 'velocity', 'u', 'u_raw', 'saturated', 'tau_human')
"""The series :func:`run` writes, one value per control period each."""
NTSM_GAINS = tuple(spec.name for spec in NTSM_PARAMS)
"""The NTSM gains, from the one table (``CONTROL`` places each by name)."""
FAILED = -1
"""``run``'s status when a value went non-finite: the scalar loop then says what."""


BLAS_SETTERS = ('scipy_openblas_set_num_threads64_', 'scipy_openblas_set_num_threads',
                'openblas_set_num_threads64_', 'openblas_set_num_threads')
"""The OpenBLAS calls that set its thread count (numpy's and scipy's builds)."""
_blas_done = False


def single_thread_blas() -> None:
    """
    Set the OpenBLAS libraries loaded in this process to one thread, once.

    The offline tools run one process per core, and their only linear algebra is the
    Kalman gain's 3 x 3 Riccati solve per run, on which OpenBLAS's threads only spin: it
    took 9 ms of CPU per solve with them and 1.3 ms without (doc/benchmarks.md).
    """
    global _blas_done
    if _blas_done:
        return
    _blas_done = True
    try:
        import scipy.linalg  # noqa: F401  (loads scipy's own OpenBLAS, which the solve uses)
        with open('/proc/self/maps', encoding='utf-8') as maps:
            paths = sorted({line.split()[-1] for line in maps if 'openblas' in line.lower()})
        for path in paths:
            library = ctypes.CDLL(path)
            for name in BLAS_SETTERS:
                if hasattr(library, name):
                    getattr(library, name)(1)
                    break
    except (ImportError, OSError):  # not Linux, or no scipy yet: only slower
        pass


single_thread_blas()


def enabled() -> bool:
    """Return True when the compiled loop is used; say once on stderr when it is not."""
    global _said
    off = os.environ.get(ENV, '1').strip() == '0'
    if numba is not None and not off:
        return True
    if not _said:
        _said = True
        why = f'{ENV}=0' if off else 'numba is not installed (pip install numba)'
        print(f'orthosis_ntsm: {why}: offline simulation runs on the scalar and numpy '
              'code, several times slower', file=sys.stderr)
    return False


def _jit(function=None, inline='never'):
    """
    Compile ``function`` with numba when it is there (cached on disk), else leave it.

    ``inline='always'`` for what takes arrays in the loop: a call passing an array costs
    its reference counting every time.
    """
    if function is None:
        return lambda f: _jit(f, inline)
    if numba is None:
        return function
    return numba.njit(cache=True, nogil=True, error_model='numpy', inline=inline)(function)


_envelope = _jit(raised_cosine_envelope)
"""``human.raised_cosine_envelope``, compiled."""


@_jit(inline='always')
def _human(t, theta_dot, tau_a, H, W, r, windows, noise):
    """``HumanTorque.torque`` (tau_k + tau_d) of run r: ``W[r, :windows]``, noise ``noise``."""
    tau_k = 0.0
    tau_d = 0.0
    if H[0] != 0.0:
        direction = math.nan   # tanh only when a window is open (most periods have none)
        for w in range(windows):
            if W[r, w, 0] < t < W[r, w, 1]:
                if math.isnan(direction):
                    direction = math.tanh(tau_a / H[2] if H[1] != 0.0 else theta_dot / H[3])
                value = W[r, w, 3] * _envelope(t, W[r, w, 0], W[r, w, 1], W[r, w, 2]) * direction
                if W[r, w, 4] != 0.0:
                    tau_k += value
                else:
                    tau_d += value
    tau_d += H[4]
    if H[5] != 0.0:
        tau_d += H[5] * math.sin(2.0 * math.pi * H[6] * t + H[7])
    if H[8] != 0.0:
        tau_d += noise
    return tau_k + tau_d


@_jit
def _clip(u_raw, limit):
    """``CurrentLimit.apply``: (u, saturated)."""
    if not math.isfinite(u_raw):
        return 0.0, True
    if u_raw > limit:
        return limit, True
    if u_raw < -limit:
        return -limit, True
    return u_raw, False


@_jit
def _power(x, p):
    """Return x ** p for x >= 0; the paper's exponents 1/2 and 3/2 by a square root."""
    if p == 0.5:
        return math.sqrt(x)
    if p == 1.5:
        return x * math.sqrt(x)
    return x ** p


@_jit
def _law(theta, velocity, theta_d, theta_d_dot, theta_d_ddot, dt, C, integral):
    """Return the law of ``C`` (NTSM or PID family): (u, u_raw, saturated, e_dot, integral)."""
    if not (math.isfinite(dt) and dt >= 0.0 and math.isfinite(theta)
            and math.isfinite(velocity) and math.isfinite(theta_d)
            and math.isfinite(theta_d_dot) and math.isfinite(theta_d_ddot)):
        return 0.0, math.nan, False, math.nan, integral
    e = theta_d - theta
    e_dot = theta_d_dot - velocity
    if C[9] != 0.0:
        abs_e_dot = abs(e_dot)
        s = e + C[10] * math.copysign(_power(abs_e_dot, C[11]), e_dot)
        p = C[15] + C[16] * abs(fastmath.cos(theta)) + C[17] * abs(velocity)
        switching = (C[13] * _power(abs(s), C[14]) + p + abs(theta_d_ddot)
                     + C[21] * _power(abs_e_dot, C[22]) + C[18])
        delta = C[20]
        if s > delta:
            sat = 1.0
        elif s < -delta:
            sat = -1.0
        else:
            sat = s / delta
        u_raw = C[19] * (C[12] * s + sat * switching)
        u, saturated = _clip(u_raw, C[4])
        return u, u_raw, saturated, e_dot, integral
    kp, ki, kd = C[23], C[24], C[25]
    candidate = integral + e * dt if ki != 0.0 else 0.0
    u_raw = kp * e + ki * candidate + kd * e_dot
    u, saturated = _clip(u_raw, C[4])
    if not saturated or (u_raw > 0.0) != (e > 0.0):
        integral = candidate
    return u, u_raw, saturated, e_dot, integral


@_jit
def _plant_row(P, r):
    """Return run r's plant constants as a tuple (held in registers, not read from memory)."""
    p = P[r]
    return (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12],
            p[13], p[14], p[15], p[16], p[17], p[18], p[19])


@_jit
def _control_row(C, r):
    """Return run r's controller constants as a tuple."""
    c = C[r]
    return (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12],
            c[13], c[14], c[15], c[16], c[17], c[18], c[19], c[20], c[21], c[22], c[23], c[24],
            c[25], c[26])


@_jit
def _human_row(H, r):
    """Return run r's human torque constants as a tuple."""
    x = H[r]
    return (x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8])


@_jit
def _sensor_row(S, r):
    """Return run r's sensor constants as a tuple."""
    x = S[r]
    return (x[0], x[1], x[2], x[3], x[4], x[5])


@_jit
def run(n, dt, substeps, theta0, theta_dot0, P, S, C, H, W, windows, sensor_noise,
        human_noise, refs, ref_index, out, slot):
    """
    Run ``n`` control periods of a block of runs, stepped together, into ``out``.

    Row r of ``P``, ``S``, ``C``, ``H`` holds run r's constants, ``W[r, :windows[r]]`` its
    effort windows, ``sensor_noise[r, k]`` and ``human_noise[r, k]`` its encoder jitter and
    human noise of period k, ``refs[ref_index[r], k]`` its reference sample at t_k;
    ``out[r, slot[c], k]`` gets series c of ``OUT`` at period k (none when ``slot[c]`` < 0:
    a sweep keeps three of the eight, and writing less memory is faster). The runs are
    independent: stepping them side by side only lets the processor overlap their
    arithmetic. Returns
    the periods done, or ``FAILED`` when a value went non-finite.
    """
    runs = P.shape[0]
    width = int(S[:, 4].max()) + 1 if runs else 1
    history = np.empty((runs, width))
    count = np.zeros(runs, dtype=np.int64)
    head = np.zeros(runs, dtype=np.int64)
    y = np.zeros(runs)
    z = np.zeros((runs, 3))
    last = np.zeros(runs)
    integral = np.zeros(runs)
    applied = np.zeros(runs)
    theta = theta0.copy()
    theta_dot = theta_dot0.copy()
    tau_human = np.empty(runs)
    u = np.zeros(runs)
    tau_ext = np.empty(runs)
    work = np.empty((WORK, runs))
    sensed = np.empty((3, runs))
    Q = np.ascontiguousarray(P.T)
    knee = runs > 0 and (P[:, 10] != 0.0).any()
    limit = np.empty(runs)
    for r in range(runs):
        limit[r] = angle_limit(P[r])
    h = dt / substeps
    plants = [_plant_row(P, r) for r in range(runs)]
    controls = [_control_row(C, r) for r in range(runs)]
    humans = [_human_row(H, r) for r in range(runs)]
    sensors = [_sensor_row(S, r) for r in range(runs)]
    for r in range(runs):
        tau_human[r] = _human(0.0, theta_dot[r], 0.0, humans[r], W, r, windows[r],
                              human_noise[r, 0])
    for k in range(n):
        for r in range(runs):
            Sr, Cr = sensors[r], controls[r]
            th = theta[r]
            # the sensor: SimCore's reading of the state at t_k
            if Sr[0] != 0.0:
                position = th
                drive = theta_dot[r]
                has_drive = True
            else:
                jittered = th + sensor_noise[r, k] if Sr[2] != 0.0 else th
                position = (math.floor(jittered / Sr[1]) * Sr[1]) if Sr[1] != 0.0 \
                    else jittered
                has_drive = Sr[3] != 0.0
                drive = 0.0
                if has_drive:
                    size = int(Sr[4]) + 1
                    history[r, head[r]] = position
                    head[r] = head[r] + 1 if head[r] + 1 < size else 0
                    if count[r] < size:
                        count[r] += 1
                    if count[r] < 2:
                        drive = 0.0 * position
                    else:
                        i = head[r] - count[r]
                        oldest = history[r, i + size if i < 0 else i]
                        drive = (position - oldest) / ((count[r] - 1) * Sr[5])
            if not math.isfinite(position):
                return FAILED
            # the controller: angle filter, velocity estimate, law
            if k == 0:
                y[r] = position
            else:
                y[r] = y[r] + Cr[0] * (position - y[r])
            filtered = y[r]
            estimate = 0.0
            if Cr[3] != 0.0 or not has_drive:
                angle = position if Cr[2] != 0.0 else filtered
                kind = Cr[1]
                if kind == 2.0:
                    if k == 0:
                        last[r] = angle
                        z[r, 1] = 0.0 * angle
                    else:
                        raw = (angle - last[r]) / dt
                        last[r] = angle
                        z[r, 1] = z[r, 1] + Cr[5] * (raw - z[r, 1])
                elif k == 0:
                    z[r, 0], z[r, 1], z[r, 2] = angle, 0.0 * angle, 0.0 * angle
                elif kind == 1.0:
                    z0, z1, z2 = z[r, 0], z[r, 1], z[r, 2]
                    d0 = z0 - angle
                    w0 = z1 - Cr[7] * np.cbrt(d0 * d0) * np.sign(d0)
                    d1 = z1 - w0
                    w1 = z2 - Cr[6] * np.sqrt(np.abs(d1)) * np.sign(d1)
                    z[r, 0], z[r, 1] = z0 + dt * w0, z1 + dt * w1
                    z[r, 2] = z2 - dt * Cr[5] * np.sign(z2 - w1)
                else:
                    z0, z1, z2 = z[r, 0], z[r, 1], z[r, 2]
                    accel = Cr[5] * applied[r] + z2
                    z0 = z0 + dt * z1 + 0.5 * dt * dt * accel
                    z1 = z1 + dt * accel
                    res = angle - z0
                    z[r, 0], z[r, 1] = z0 + Cr[6] * res, z1 + Cr[7] * res
                    z[r, 2] = z2 + Cr[8] * res
                estimate = z[r, 1]
            velocity = estimate if (Cr[3] != 0.0 or not has_drive) else drive
            if Cr[26] != 0.0 and (Cr[3] != 0.0 or not has_drive):
                filtered = z[r, 0]
            sensed[0, r], sensed[1, r], sensed[2, r] = position, filtered, velocity
        for r in range(runs):
            # the law of every run, after every run's reading and estimate (their chains
            # of dependent operations then overlap in the processor)
            Cr = controls[r]
            th = theta[r]
            position, filtered, velocity = sensed[0, r], sensed[1, r], sensed[2, r]
            j = ref_index[r]
            ref_dot = refs[j, k, 1]
            ur, u_raw, saturated, e_dot, integral[r] = _law(
                filtered, velocity, refs[j, k, 0], ref_dot, refs[j, k, 2], dt, Cr, integral[r])
            applied[r] = ur
            u[r] = ur
            for c, value in ((0, th), (1, theta_dot[r]), (2, position), (3, ref_dot - e_dot),
                             (4, ur), (5, u_raw), (6, 1.0 if saturated else 0.0),
                             (7, tau_human[r])):
                if slot[c] >= 0:
                    out[r, slot[c], k] = value
            if not (math.isfinite(theta_dot[r]) and math.isfinite(tau_human[r])):
                return FAILED
            tau_ext[r] = plants[r][9] * ur + tau_human[r]
        # the plant over the period with the current and the human torque held: each
        # sub-step's RK4 of every run side by side, the stick-slip rules around it
        if runs >= VECTOR:
            for _ in range(substeps):
                substep_block(theta, theta_dot, tau_ext, h, P, Q, knee, limit, work)
        else:
            for r in range(runs):
                th, v, tau, Pr = theta[r], theta_dot[r], tau_ext[r], plants[r]
                for _ in range(substeps):
                    th, v = substep_one(th, v, tau, h, Pr)
                theta[r], theta_dot[r] = th, v
        t = (k + 1) * dt
        for r in range(runs):
            if not (math.isfinite(theta[r]) and math.isfinite(theta_dot[r])):
                return FAILED
            tau_human[r] = _human(t, theta_dot[r], plants[r][9] * u[r], humans[r], W, r,
                                  windows[r], human_noise[r, k + 1])
    return n


_smoothstep = _jit(reference_smoothstep)
"""``reference._smoothstep``, compiled."""


@_jit
def _sample(t, R, terms):
    """Return the sinusoid's or the multisine's ``sample(t)``; ``terms`` rows: (k, phase)."""
    w, w_dot, w_ddot = _smoothstep(t, R[3])
    omega = R[2]
    if terms.shape[0] == 0:
        sin, cos = fastmath.sin(omega * t), fastmath.cos(omega * t)
        a = R[1]
        y, y_dot, y_ddot = a * sin, a * omega * cos, -a * omega * omega * sin
    else:
        y = y_dot = y_ddot = 0.0
        for i in range(terms.shape[0]):
            k = terms[i, 0]
            arg = k * omega * t + terms[i, 1]
            sin = fastmath.sin(arg)
            y += sin / k
            y_dot += fastmath.cos(arg)
            y_ddot -= k * sin
        c = R[4]
        y, y_dot, y_ddot = c * y, c * omega * y_dot, c * omega * omega * y_ddot
    return (R[0] + w * y, w_dot * y + w * y_dot,
            w_ddot * y + 2.0 * w_dot * y_dot + w * y_ddot)


@_jit
def _multisine_samples(n, dt, R, terms, out):
    """``_sample(k dt)`` of a multisine for k < n into ``out``, a term at a time (vectorised)."""
    omega, c = R[2], R[4]
    y, y_dot, y_ddot = np.zeros(n), np.zeros(n), np.zeros(n)
    for i in range(terms.shape[0]):
        k, phase = terms[i, 0], terms[i, 1]
        if abs(k * omega * ((n - 1) * dt)) + abs(phase) <= fastmath.COS_LIMIT:
            for j in range(n):
                arg = k * omega * (j * dt) + phase
                sin = fastmath.sin_kernel(arg)
                y[j] += sin / k
                y_dot[j] += fastmath.cos_kernel(arg)
                y_ddot[j] -= k * sin
        else:
            for j in range(n):
                arg = k * omega * (j * dt) + phase
                sin = fastmath.sin(arg)
                y[j] += sin / k
                y_dot[j] += fastmath.cos(arg)
                y_ddot[j] -= k * sin
    for j in range(n):
        w, w_dot, w_ddot = _smoothstep(j * dt, R[3])
        a, b, e = c * y[j], c * omega * y_dot[j], c * omega * omega * y_ddot[j]
        out[j, 0], out[j, 1] = R[0] + w * a, w_dot * a + w * b
        out[j, 2] = w_ddot * a + 2.0 * w_dot * b + w * e


@_jit
def reference_samples(n, dt, R, terms, period):
    """Return ``reference.sample(k dt)`` for k < n (n x 3); ``period`` > 0: SampledReference."""
    out = np.empty((n, 3))
    if period <= 0.0 and terms.shape[0] > 0:
        _multisine_samples(n, dt, R, terms, out)
        return out
    for k in range(n):
        t = k * dt
        if period > 0.0:
            t_j = math.floor(t / period + 1e-9) * period
            a, b, c = _sample(t_j, R, terms)
            h = t - t_j
            out[k, 0], out[k, 1], out[k, 2] = a + h * b + 0.5 * h * h * c, b + h * c, c
        else:
            out[k, 0], out[k, 1], out[k, 2] = _sample(t, R, terms)
    return out


def reference_table(reference, n: int, dt: float) -> np.ndarray:
    """Return ``reference.sample(k dt)`` for k < n as an n x 3 array (compiled)."""
    period = 0.0
    if isinstance(reference, SampledReference):
        period, reference = reference.period, reference.reference
    terms = np.zeros((0, 2))
    gain = 0.0
    if isinstance(reference, MultisineReference):
        terms = np.array([(float(k), float(phase)) for k, phase in reference._terms])
        gain = reference._gain
    r = np.array([reference.mean, reference.amplitude, reference.frequency,
                  reference.smooth_start, gain], dtype=float)
    return reference_samples(n, float(dt), r, terms, float(period))


def pack(scenario: Scenario, controller: Controller) -> tuple[np.ndarray, ...]:
    """Return the constants (P, S, C, H, W) of one case for :func:`run`."""
    p = scenario.plant
    knee = p.passive_knee
    k = [0.0] * 8 if knee is None else [knee.a1, knee.b1, knee.a2, knee.b2, knee.a3,
                                        knee.b3, knee.a0, knee.damping]
    plant = np.array([1.0 / p.inertia, p.mgl, p.viscous, p.coulomb, p.stiction,
                      p.range_low, p.range_high, p.end_stop_stiffness, p.end_stop_damping,
                      p.torque_constant, knee is not None,
                      p.coulomb == 0.0 and p.stiction == 0.0, *k], dtype=float)
    enc = scenario.encoder
    sensor = np.array([enc.ideal, enc.resolution(scenario.orthosis.gear_ratio),
                       bool(enc.noise_std), enc.driver_velocity != 'none', enc.velocity_window,
                       scenario.control_period], dtype=float)
    est = controller.velocity_estimator
    if isinstance(est, DisturbanceObserver):
        kind, consts = 0.0, (est.input_gain, *est._gain)
    elif isinstance(est, LevantDifferentiator):
        kind, consts = 1.0, (*est._k, 0.0)
    else:
        kind, consts = 2.0, (est._smooth._a, 0.0, 0.0, 0.0)
    law = controller.law
    ntsm = isinstance(law, NtsmLaw)
    values = {'a': controller.position_filter._a, 'estimator': kind,
              'raw_angle': controller._raw_angle,
              'estimate_velocity': controller.estimate_velocity,
              'limit': law.limit.max_current, 'ntsm': ntsm, 'inv_as_gs': 1.0,
              'two_minus_gs': 1.0, 'kp': 0.0, 'ki': 0.0, 'kd': 0.0,
              'law_angle': controller._estimate_angle,
              **{f'e{i}': value for i, value in enumerate(consts)},
              **dict.fromkeys(NTSM_GAINS, 1.0)}
    if ntsm:
        values.update(law.gains, inv_as_gs=law._inv_as_gs, two_minus_gs=law._two_minus_gs,
                      delta=law._delta)
    else:
        values.update(kp=law._kp, ki=law._ki, kd=law._kd)
    control = np.array([values[name] for name in CONTROL], dtype=float)
    h = scenario.human
    human = np.array([bool(h.windows), h.relative_to == 'actuator', h.torque_scale,
                      h.velocity_scale, h.constant, h.amplitude, h.frequency, h.phase,
                      h.noise_std != 0.0], dtype=float)
    windows = np.array([(w.start, w.end, w.ramp, w.sign * w.magnitude, w.channel == 'tau_k')
                        for w in h.windows], dtype=float).reshape(len(h.windows), 5)
    return plant, sensor, control, human, windows


def simulate_block(items: Sequence[tuple[Scenario, Controller]], refs: np.ndarray,
                   ref_index: Sequence[int], n: int,
                   names: Sequence[str] = OUT) -> np.ndarray | None:
    """
    Return the series ``names`` of runs that share period and sub-steps (runs x names x n).

    ``items`` are (scenario, controller) pairs, ``refs[ref_index[r]]`` run r's reference
    table (``reference_table``). None if a value went non-finite in some run.
    """
    packs = [pack(scenario, controller) for scenario, controller in items]
    runs = len(packs)
    width = max([len(p[4]) for p in packs] + [1])
    windows = np.zeros((runs, width, 5))
    counts = np.zeros(runs, dtype=np.int64)
    sensor_noise = np.zeros((runs, n + 1))
    noise = np.zeros((runs, n + 1))
    for r, ((scenario, _), p) in enumerate(zip(items, packs)):
        counts[r] = len(p[4])
        windows[r, :counts[r]] = p[4]
        jitter, human = noise_tables(scenario, n)
        if jitter is not None:
            sensor_noise[r] = jitter
        if human is not None:
            noise[r] = human
    first = items[0][0]
    out = np.empty((runs, len(names), n))
    slot = np.array([names.index(name) if name in names else -1 for name in OUT])
    done = run(n, float(first.control_period), int(first.substeps),
               np.array([float(s.initial_theta) for s, _ in items]),
               np.array([float(s.initial_theta_dot) for s, _ in items]),
               *(np.stack([p[i] for p in packs]) for i in range(4)), windows, counts,
               sensor_noise, noise, refs, np.asarray(ref_index, dtype=np.int64), out, slot)
    return out if done == n else None
