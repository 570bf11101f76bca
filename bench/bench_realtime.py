# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Real-time mode of the full graph at 1 kHz: tick periods, late ticks, state->command latency.

Method. ``orthosis_experiment --mode realtime`` runs the four nodes; this script adds one
observer node (EventsExecutor) in the same private domain that subscribes to
``joint_states`` (the simulator's ticks) and ``current_command`` (the controller's
ticks) and takes ``time.monotonic_ns()`` at each arrival. Periods are the differences
of arrival times of one topic (they include the transport's jitter, so they bound the
timers' own jitter from above). A tick is "more than 5 ms late" when it arrives more than
5 ms after the previous one was due one period later. Latency joint_states ->
current_command is, for each command, the time since the newest joint_states that
arrived before it at the observer: both go through the same observer, so its own delay
largely cancels. The controller and simulator timers are not phase-locked, so this
latency includes up to one control period of phase offset by construction.
Targets (issue 3): p99 period error <= 100 us, p99 latency <= 1 ms, no tick > 5 ms late.
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from baseline import bare_loop, describe  # noqa: E402

from orthosis_ntsm.ros_env import localhost_env  # noqa: E402

RESULTS = Path(__file__).resolve().parent / 'results'
PERIOD_NS = 1_000_000
LATE_NS = 5_000_000


def period_stats(arrivals: list[int], skip: float = 1.0) -> dict:
    """Return p50/p99/max period [us], p99 |period error| [us] and late ticks."""
    t = np.asarray(arrivals, dtype=np.int64)
    t = t[t >= t[0] + int(skip * 1e9)] if len(t) else t
    d = np.diff(t)
    if len(d) == 0:
        return {'count': 0}
    return {
        'count': int(len(t)),
        'period_p50_us': float(np.percentile(d, 50) / 1e3),
        'period_p99_us': float(np.percentile(d, 99) / 1e3),
        'period_max_us': float(d.max() / 1e3),
        'period_error_p99_us': float(np.percentile(np.abs(d - PERIOD_NS), 99) / 1e3),
        'late_over_5ms': int(np.sum(d - PERIOD_NS > LATE_NS)),
    }


def main() -> int:
    """Run the bench, print the figures and write bench/results/bench_realtime.json."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=30.0)
    parser.add_argument('--domain-id', type=int, default=97)
    parser.add_argument('--baseline', type=float, default=10.0,
                        help='seconds of the bare 1 kHz loop run first, alone (0 = skip)')
    args = parser.parse_args()
    floor = bare_loop(args.baseline) if args.baseline > 0 else None
    if floor is not None:
        print(describe(floor), flush=True)
    os.environ.update(localhost_env(os.environ, args.domain_id))
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    rclpy.init()
    node = rclpy.create_node('bench_realtime_observer')
    states: list[int] = []
    commands: list[int] = []
    latency: list[int] = []

    def on_state(_msg) -> None:
        states.append(time.monotonic_ns())

    def on_command(_msg) -> None:
        now = time.monotonic_ns()
        commands.append(now)
        if states:
            latency.append(now - states[-1])

    node.create_subscription(JointState, 'joint_states', on_state, 100)
    node.create_subscription(Float64, 'current_command', on_command, 100)
    executor = EventsExecutor()
    executor.add_node(node)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, '-m', 'orthosis_ntsm.experiment', '--scenario', 'dummy',
               '--mode', 'realtime', '--duration', str(args.duration), '--out',
               str(Path(tmp) / 'run'), '--domain-id', str(args.domain_id)]
        runner = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  text=True)
        while runner.poll() is None:
            executor.spin_once(timeout_sec=0.1)
        output = runner.stdout.read()
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown()
    if runner.returncode != 0:
        print(output, file=sys.stderr)
        return 1
    lat = np.asarray(latency[1000:] if len(latency) > 2000 else latency, dtype=float) / 1e3
    result = {
        'bench': 'realtime', 'duration_s': args.duration, 'cpus': os.cpu_count(),
        'loadavg_1min': os.getloadavg()[0],
        'simulator_ticks': period_stats(states), 'controller_ticks': period_stats(commands),
        'latency_p50_us': float(np.percentile(lat, 50)) if len(lat) else None,
        'latency_p99_us': float(np.percentile(lat, 99)) if len(lat) else None,
        'latency_percentiles_us': ({str(q): float(np.percentile(lat, q))
                                    for q in (10, 50, 90, 95, 98, 99, 99.9)}
                                   if len(lat) else None),
        'baseline': floor,
        'targets': {'period_error_p99_us': 100.0, 'latency_p99_us': 1000.0,
                    'late_over_5ms': 0},
    }
    for name in ('simulator_ticks', 'controller_ticks'):
        s = result[name]
        print(f'{name}: n={s.get("count")} period p50 {s.get("period_p50_us", 0):.0f} us, '
              f'p99 {s.get("period_p99_us", 0):.0f} us, max {s.get("period_max_us", 0):.0f} '
              f'us, p99 |error| {s.get("period_error_p99_us", 0):.0f} us, '
              f'>5 ms late: {s.get("late_over_5ms")}')
    print(f'joint_states -> current_command latency: p50 {result["latency_p50_us"]:.0f} us, '
          f'p99 {result["latency_p99_us"]:.0f} us (load average {result["loadavg_1min"]:.1f})')
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / 'bench_realtime.json').write_text(json.dumps(result, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
