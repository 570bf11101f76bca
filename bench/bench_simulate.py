# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
How many times faster than real time a 20 s scenario simulates offline (target >= 50x).

Baseline, measured in the same run: the plant alone stepped for the same number of
periods with a constant current, so the figure shows what the controller, reference,
encoder and recording add on top of the physics.
"""

import argparse
import json
from pathlib import Path
import statistics
import time

from orthosis_sim.closed_loop import simulate
from orthosis_sim.scenario import load_scenario
from orthosis_sim.world import SimCore


def plant_only(scenario, steps: int) -> float:
    """Return the seconds taken to step the plant alone ``steps`` periods."""
    core = SimCore(scenario)
    start = time.perf_counter()
    for k in range(steps):
        core.step(1.0, k + 1)
    return time.perf_counter() - start


def closed_loop(scenario, law: str) -> float:
    """Return the seconds taken by one offline closed-loop run."""
    start = time.perf_counter()
    simulate(scenario, law)
    return time.perf_counter() - start


def main() -> None:
    """Measure, print and write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default='dummy')
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--json', type=Path, default=Path('bench/results/bench_simulate.json'))
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    sim_seconds = scenario.duration
    steps = scenario.steps
    rows = {'plant only (baseline)': [plant_only(scenario, steps) for _ in range(args.repeats)]}
    for law in ('ntsm', 'pid'):
        rows[f'closed loop, {law}'] = [closed_loop(scenario, law) for _ in range(args.repeats)]
    result = {'scenario': scenario.name, 'simulated_seconds': sim_seconds, 'steps': steps,
              'repeats': args.repeats, 'target_realtime_factor': 50.0, 'runs': {}}
    print(f'{scenario.name}: {sim_seconds:g} s simulated, {steps} periods, '
          f'best of {args.repeats}')
    base = min(rows['plant only (baseline)'])
    for name, times in rows.items():
        best = min(times)
        factor = sim_seconds / best
        result['runs'][name] = {'best_s': best, 'median_s': statistics.median(times),
                                'realtime_factor': factor, 'vs_baseline': best / base}
        print(f'  {name:<24} {best:7.3f} s  {factor:7.1f}x real time  '
              f'{best / base:5.2f}x the plant alone')
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    print(f'wrote {args.json}')


if __name__ == '__main__':
    main()
