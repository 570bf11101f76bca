# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
CPU time of one real-time period of the controller's and the simulator's cores, no ROS.

The controller: a joint state decoded from its CDR bytes, judged and kept
(``ControlLoop.on_joint_state``), the tick (``tick`` and ``complete``: estimator, law,
safety gate), the command and the ``controller_state`` row encoded, the safety events
taken; a reference every 10th period. The simulator: one ``SimCore.step`` (plant, wearer,
sensor) and its ``joint_states`` and ``human_torque`` encoded. Each figure is the best of
``--repeat`` batches of the thread's CPU time (``time.thread_time``, so another process
taking the CPU does not count) per period, in microseconds. To compare two commits, run
it with ``PYTHONPATH`` set to each tree in turn (``git archive``). What the nodes add
(rclpy, Fast DDS, the kernel) is in bench_cpu.py.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from types import SimpleNamespace

from orthosis_ntsm.bag.cdr import CommandCodec
from orthosis_ntsm.bag.cdr import encode_float64
from orthosis_ntsm.bag.cdr import Float64ArrayEncoder
from orthosis_ntsm.bag.cdr import JointStateDecoder
from orthosis_ntsm.bag.cdr import JointStateEncoder
from orthosis_ntsm.core.command import CommandForm
from orthosis_ntsm.core.control_loop import ControlLoop
from orthosis_ntsm.core.controller_state import STATE_FIELDS
from orthosis_ntsm.core.lockstep import TickDecision
from orthosis_ntsm.core.param_sets import ControllerParams
from orthosis_ntsm.core.safety import SafetyState
from orthosis_sim.world import SimCore

MS = 1_000_000
T0 = 1_700_000_000 * 1_000_000_000


def reference(t_ns: int, theta: float) -> SimpleNamespace:
    """Return a JointTrajectory-like setpoint for the knee at ``t_ns``."""
    stamp = SimpleNamespace(sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    point = SimpleNamespace(positions=[theta], velocities=[0.1], accelerations=[0.0],
                            time_from_start=SimpleNamespace(sec=0, nanosec=0))
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp), joint_names=['knee'],
                           points=[point])


def controller_period():
    """Return ``period(k)``: one real-time period of the controller's core, enabled."""
    params = ControllerParams()
    loop = ControlLoop(params, lockstep=False, wall=0.0)
    state_bytes = JointStateEncoder(('knee',), 1, 1, 1)
    decoder = JointStateDecoder()
    row = Float64ArrayEncoder(STATE_FIELDS, len(STATE_FIELDS))
    codec = CommandCodec(CommandForm.of(params))

    def period(k: int) -> None:
        t = T0 + k * MS
        theta = 0.5 + 0.1 * math.sin(k * 1e-3)
        if k % 10 == 0:
            loop.on_reference(reference(t, theta), t)
        data = state_bytes.encode(t, (theta,), (0.0,), (0.1,))
        loop.on_joint_state(*decoder.decode(data), t + 100_000, k * 1e-3)
        loop.take_events(k * 1e-3)
        tick_ns = t + 600_000
        if loop.tick(tick_ns, k * 1e-3) is TickDecision.RUN:
            tick = loop.complete(tick_ns, k * 1e-3)
            codec.encode(tick.u)
            row.encode(tick.row(tick_ns / 1e9 + 1e-5))
            loop.take_events(k * 1e-3)

    for k in range(500):
        period(k)
    loop.supervisor.enable(True, (T0 + 499 * MS + 200_000) / 1e9)
    if loop.supervisor.state is not SafetyState.ENABLED:
        raise SystemExit('bench_tick: the controller did not enable')
    return period


def simulator_period():
    """Return ``period(k)``: one real-time period of the simulator's core."""
    core = SimCore.from_scenario('dummy')
    state_bytes = JointStateEncoder(('knee',), 1, 1, 1)

    def period(k: int) -> None:
        effort = core.step(0.5 * math.sin(k * 1e-3), k + 1)
        position, velocity = core.reading
        state_bytes.encode(T0 + k * MS, (position,), (velocity,), (effort,))
        encode_float64(core.tau_human)
    return period


def best_us(period, periods: int, repeat: int, start: int) -> float:
    """Return the least CPU time per period [us] over ``repeat`` batches of ``periods``."""
    best = math.inf
    k = start
    for _ in range(repeat):
        begin = time.thread_time()
        for _ in range(periods):
            period(k)
            k += 1
        best = min(best, (time.thread_time() - begin) / periods)
    return best * 1e6


def main() -> int:
    """Print the CPU time per period of each core."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--periods', type=int, default=4000, help='periods per batch')
    parser.add_argument('--repeat', type=int, default=5, help='batches (the best counts)')
    args = parser.parse_args()
    for name, make in (('controller', controller_period), ('simulator', simulator_period)):
        us = best_us(make(), args.periods, args.repeat, 1000)
        print(f'{name}: {us:.1f} us CPU per period ({us / 10:.2f} % of a core at 1 kHz)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
