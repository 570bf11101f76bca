# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Sweeps and tuning at scale: batch speed, identical results everywhere, tuned vs paper gains.

1. Speed (target >= 15x): the robustness sweep (config/sweeps/robustness.yaml, 1000 runs
   of 20 s) by ``run_sweep`` on all cores, against ``simulate`` called once per run. The
   baseline times ``--baseline-calls`` runs spread over the sweep and scales to all of
   them (1000 calls would take a quarter of an hour); both measured in this run. The
   sweep on one worker is reported too, and the CPU time both take (on a busy machine
   the fairer ratio); the sweep's files and report stay next to the JSON.
2. Identity: a small sweep with ``--workers 1``, ``--workers 2`` and on a Dask cluster of
   two workers started on 127.0.0.1 gives byte-identical results.csv files.
3. Tuning (target: tuned beats the paper on held-out plants, both laws): orthosis_tune on
   tune_ntsm.yaml and tune_pid.yaml, the same plants, optimizer and budget; its outputs
   and a figure of both laws held out go next to the JSON.
"""

import argparse
import contextlib
import io
import json
import os
from pathlib import Path
import random
import resource
import shutil
import tempfile
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '43')

from orthosis_ntsm.analysis.sweep import default_workers, run_sweep  # noqa: E402
from orthosis_ntsm.analysis.sweep_report import read_results, write_report  # noqa: E402
from orthosis_ntsm.analysis.sweep_spec import build_runs, load_spec, parse_spec  # noqa: E402
from orthosis_ntsm.analysis.tune_report import held_out_bars  # noqa: E402
from orthosis_ntsm.cli import tune as tune_cli  # noqa: E402
from orthosis_sim.closed_loop import simulate  # noqa: E402

SWEEPS = Path(__file__).resolve().parents[1] / 'config' / 'sweeps'
TARGET = 15.0


def cpu_seconds() -> float:
    """Return the CPU time of this process and its finished children [s]."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), \
        resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def speed(runs_wanted: int, baseline_calls: int, workers: int, out: Path) -> dict:
    """Time ``runs_wanted`` runs spread over the robustness sweep, and the baseline."""
    spec = load_spec(SWEEPS / 'robustness.yaml')
    every = build_runs(spec)
    runs = every[::max(1, len(every) // runs_wanted)][:runs_wanted]
    sample = random.Random(1).sample(range(len(runs)), min(baseline_calls, len(runs)))
    start, cpu = time.perf_counter(), cpu_seconds()
    for i in sample:
        case = runs[i].case
        simulate(case.scenario, case.law, case.gains, case.duration)
    per_call = (time.perf_counter() - start) / len(sample)
    cpu_per_call = (cpu_seconds() - cpu) / len(sample)
    result = {'runs': len(runs), 'run_seconds': spec.duration, 'baseline_calls': len(sample),
              'simulate_per_call_s': per_call, 'simulate_cpu_per_call_s': cpu_per_call,
              'simulate_all_s': per_call * len(runs),
              'target': TARGET, 'sweeps': {}}
    for count in sorted({1, workers}, reverse=True):
        folder = out / f'robustness_workers_{count}'
        shutil.rmtree(folder, ignore_errors=True)
        start, cpu = time.perf_counter(), cpu_seconds()
        run_sweep(runs, spec.axes, folder, workers=count, progress=False)
        took, used = time.perf_counter() - start, cpu_seconds() - cpu
        result['sweeps'][str(count)] = {'seconds': took, 'ratio': per_call * len(runs) / took,
                                        'cpu_seconds': used,
                                        'cpu_ratio': cpu_per_call * len(runs) / used}
    write_report(folder, spec, read_results(folder / 'results.csv'))
    return result


def identity(workers: int) -> dict:
    """Run one small sweep three ways and compare the files byte for byte."""
    from distributed import LocalCluster
    spec = parse_spec({'scenarios': ['dummy', 'subject2'], 'laws': ['ntsm', 'pid'],
                       'duration': 3.0, 'samples': {
                           'n': 10, 'seed': 5, 'plant.inertia': {'relative': 0.3},
                           'human.noise.std': {'uniform': [0.0, 0.5]},
                           'encoder.noise_std': {'uniform': [0.0, 0.002]}}}, 'identity')
    runs = build_runs(spec)
    files = {}
    with tempfile.TemporaryDirectory() as out, \
            LocalCluster(n_workers=2, threads_per_worker=1, host='127.0.0.1',
                         dashboard_address=None, processes=True) as cluster:
        for name, count, address in (('workers 1', 1, None), ('workers 2', workers, None),
                                     ('dask', 1, cluster.scheduler_address)):
            folder = Path(out) / name.replace(' ', '_')
            run_sweep(runs, spec.axes, folder, workers=count, scheduler=address,
                      progress=False)
            files[name] = (folder / 'results.csv').read_bytes()
    first = files['workers 1']
    return {'runs': len(runs), 'identical': {k: v == first for k, v in files.items()}}


def tuning(workers: int, out: Path) -> dict:
    """Tune both laws with orthosis_tune (same plants, same budget); judge them held out."""
    results, rows = [], {}
    for law in ('ntsm', 'pid'):
        folder = out / f'tune_{law}'
        start = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            code = tune_cli.main([str(SWEEPS / f'tune_{law}.yaml'), '--out', str(folder),
                                  '--workers', str(workers), '--json'])
        if code:
            raise SystemExit(f'orthosis_tune {law} exited {code}')
        result = json.loads((folder / 'result.json').read_text(encoding='utf-8'))
        results.append(result)
        held = result['held_out']
        rows[law] = {'budget': result['budget'], 'seconds': time.perf_counter() - start,
                     'gains': result['gains'], 'cost': result['cost'],
                     'baseline_cost': result['baseline_cost'],
                     'held_out_cost': held['tuned']['cost'],
                     'held_out_baseline_cost': held['paper']['cost'],
                     'held_out_better': held['tuned']['cost'] < held['paper']['cost']}
    rows['figure'] = str(held_out_bars(out / 'tune_held_out.png', results))
    return rows


def main() -> None:
    """Measure, print and write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--runs', type=int, default=1000, help='runs of the speed sweep')
    parser.add_argument('--baseline-calls', type=int, default=20)
    parser.add_argument('--workers', type=int, default=default_workers())
    parser.add_argument('--skip-tune', action='store_true')
    parser.add_argument('--json', type=Path, default=Path('bench/results/bench_sweep.json'))
    args = parser.parse_args()
    result = {'load_average': os.getloadavg(), 'workers': args.workers}
    s = result['speed'] = speed(args.runs, args.baseline_calls, args.workers, args.json.parent)
    print(f'speed: {s["runs"]} runs of {s["run_seconds"]:g} s; simulate '
          f'{s["simulate_per_call_s"]:.3f} s per call ({s["baseline_calls"]} calls timed) -> '
          f'{s["simulate_all_s"]:.0f} s for all')
    for count, row in s['sweeps'].items():
        verdict = 'meets' if row['ratio'] >= TARGET else 'misses'
        print(f'  sweep, {count} worker(s): {row["seconds"]:.1f} s, {row["ratio"]:.1f}x faster '
              f'({verdict} the {TARGET:g}x target); CPU time {row["cpu_ratio"]:.1f}x less')
    i = result['identity'] = identity(args.workers)
    print(f'identity: {i["runs"]} runs; results.csv identical to workers 1: {i["identical"]}')
    if not args.skip_tune:
        t = result['tuning'] = tuning(args.workers, args.json.parent)
        for law in ('ntsm', 'pid'):
            row = t[law]
            print(f'tune {law}: budget {row["budget"]}, {row["seconds"]:.0f} s; cost '
                  f'{row["cost"]:.5f} (paper {row["baseline_cost"]:.5f}); held out '
                  f'{row["held_out_cost"]:.5f} (paper {row["held_out_baseline_cost"]:.5f}): '
                  f'{"better" if row["held_out_better"] else "NOT better"}')
    result['load_average_after'] = os.getloadavg()
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    print(f'wrote {args.json} (load average {result["load_average"][0]:.1f} before, '
          f'{result["load_average_after"][0]:.1f} after)')


if __name__ == '__main__':
    main()
