# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Sweeps and tuning at scale: compiled against numpy batch, identical results, tuned gains.

1. Speed (target >= 5,000x real time in aggregate on 2 workers): the robustness sweep
   (config/sweeps/robustness.yaml, 1000 runs of 20 s) by ``run_sweep`` on the compiled
   loop, against the same sweep on the numpy batch (``ORTHOSIS_NUMBA=0``), both in this
   run, on ``--workers`` and on one worker; wall and CPU time. ``simulate`` on the scalar
   loop, ``--baseline-calls`` runs of the sweep, is timed too (the per-run loop).
2. Identity: a small sweep with ``--workers 1``, ``--workers 2`` and on a Dask cluster of
   two workers started on 127.0.0.1 gives byte-identical results.csv files.
3. Tuning at scale (target <= 30 s on 2 workers): orthosis_tune's NTSM study with 16
   plants of 12 s and a budget of 500 gain sets, compiled, and the numpy batch on
   ``--tune-baseline-budget`` gain sets scaled to 500.
4. Tuning (target: tuned beats the paper on held-out plants, both laws): orthosis_tune on
   tune_ntsm.yaml and tune_pid.yaml, the same plants, optimizer and budget; its outputs
   and a figure of both laws held out go next to the JSON.
"""

import argparse
import contextlib
import csv
import io
import json
import math
import os
from pathlib import Path
import platform
import random
import resource
import shutil
import subprocess
import tempfile
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '43')

from orthosis_ntsm.analysis.sweep import default_workers  # noqa: E402
from orthosis_ntsm.analysis.sweep import engine  # noqa: E402
from orthosis_ntsm.analysis.sweep import run_sweep  # noqa: E402
from orthosis_ntsm.analysis.sweep_report import read_results  # noqa: E402
from orthosis_ntsm.analysis.sweep_report import write_report  # noqa: E402
from orthosis_ntsm.analysis.sweep_spec import build_runs  # noqa: E402
from orthosis_ntsm.analysis.sweep_spec import load_spec  # noqa: E402
from orthosis_ntsm.analysis.sweep_spec import parse_spec  # noqa: E402
from orthosis_ntsm.analysis.tune import tune  # noqa: E402
from orthosis_ntsm.analysis.tune import TUNE_KEYS  # noqa: E402
from orthosis_ntsm.analysis.tune import tune_spec  # noqa: E402
from orthosis_ntsm.analysis.tune_report import held_out_bars  # noqa: E402
from orthosis_ntsm.cli import tune as tune_cli  # noqa: E402
from orthosis_sim import batch_kernel  # noqa: E402
from orthosis_sim.closed_loop import simulate  # noqa: E402
import yaml  # noqa: E402

SWEEPS = Path(__file__).resolve().parents[1] / 'config' / 'sweeps'
TARGET = 5000.0
"""Aggregate real-time factor of the sweep on the workers (simulated s per wall s)."""
TUNE_BUDGET, TUNE_PLANTS, TUNE_TARGET = 500, 16, 30.0


def commit() -> str:
    """Return the short commit the bench runs at."""
    done = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], capture_output=True,
                          text=True, cwd=Path(__file__).resolve().parent)
    return done.stdout.strip()


def machine() -> str:
    """Return a one-line description of the machine."""
    model = next((line.split(':', 1)[1].strip() for line in
                  Path('/proc/cpuinfo').read_text().splitlines()
                  if line.startswith('model name')), platform.processor())
    return (f'{os.cpu_count()} cores, {model}, Linux {platform.release()}, '
            f'Python {platform.python_version()}')


def cpu_seconds() -> float:
    """Return the CPU time of this process and its finished children [s]."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), \
        resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


@contextlib.contextmanager
def numpy_batch():
    """Run the sweeps inside on the numpy batch (workers fork with the variable)."""
    os.environ[batch_kernel.ENV] = '0'
    try:
        yield
    finally:
        del os.environ[batch_kernel.ENV]


def csv_difference(first: Path, second: Path) -> float:
    """Return the largest relative difference between the numbers of two results.csv."""
    worst = 0.0
    with first.open(encoding='utf-8') as a, second.open(encoding='utf-8') as b:
        for row_a, row_b in zip(csv.reader(a), csv.reader(b)):
            for x, y in zip(row_a, row_b):
                try:
                    x, y = float(x), float(y)
                except ValueError:
                    if x != y:
                        return math.inf
                    continue
                if x != y:
                    worst = max(worst, abs(x - y) / max(abs(x), abs(y)))
    return worst


def timed_sweep(runs, axes, folder: Path, workers: int) -> dict:
    """Run a sweep into a fresh ``folder``; return its wall and CPU seconds."""
    shutil.rmtree(folder, ignore_errors=True)
    start, cpu = time.perf_counter(), cpu_seconds()
    run_sweep(runs, axes, folder, workers=workers, progress=False)
    return {'seconds': time.perf_counter() - start, 'cpu_seconds': cpu_seconds() - cpu}


def speed(runs_wanted: int, baseline_calls: int, workers: int, out: Path) -> dict:
    """Time the robustness sweep compiled and on the numpy batch, and ``simulate``."""
    spec = load_spec(SWEEPS / 'robustness.yaml')
    every = build_runs(spec)
    runs = every[::max(1, len(every) // runs_wanted)][:runs_wanted]
    simulated = sum(run.case.steps * run.case.scenario.control_period for run in runs)
    sample = random.Random(1).sample(range(len(runs)), min(baseline_calls, len(runs)))
    start, cpu = time.perf_counter(), cpu_seconds()
    for i in sample:
        case = runs[i].case
        simulate(case.scenario, case.law, case.gains, case.duration, compiled=False)
    per_call = (time.perf_counter() - start) / len(sample)
    cpu_per_call = (cpu_seconds() - cpu) / len(sample)
    result = {'runs': len(runs), 'run_seconds': spec.duration, 'simulated_seconds': simulated,
              'baseline_calls': len(sample), 'simulate_per_call_s': per_call,
              'simulate_cpu_per_call_s': cpu_per_call, 'target': TARGET, 'sweeps': {}}
    for count in sorted({1, workers}, reverse=True):
        row = {}
        for engine_name in ('compiled', 'numpy'):
            folder = out / f'robustness_{engine_name}_workers_{count}'
            with numpy_batch() if engine_name == 'numpy' else contextlib.nullcontext():
                row[engine_name] = timed_sweep(runs, spec.axes, folder, count)
            row[engine_name]['realtime'] = simulated / row[engine_name]['seconds']
            row[engine_name]['cpu_realtime'] = simulated / row[engine_name]['cpu_seconds']
        row['speedup'] = row['numpy']['seconds'] / row['compiled']['seconds']
        row['cpu_speedup'] = row['numpy']['cpu_seconds'] / row['compiled']['cpu_seconds']
        row['metrics_max_rel_difference'] = csv_difference(
            out / f'robustness_compiled_workers_{count}' / 'results.csv',
            out / f'robustness_numpy_workers_{count}' / 'results.csv')
        result['sweeps'][str(count)] = row
    folder = out / f'robustness_compiled_workers_{workers}'
    write_report(folder, spec, read_results(folder / 'results.csv'))
    return result


def tune_speed(workers: int, baseline_budget: int) -> dict:
    """Time orthosis_tune's NTSM study at 500 gain sets x 16 plants x 12 s, both engines."""
    data = yaml.safe_load((SWEEPS / 'tune_ntsm.yaml').read_text(encoding='utf-8'))
    data['samples']['n'] = TUNE_PLANTS // len(data['scenarios'])
    rows = {}
    for engine_name, budget in (('compiled', TUNE_BUDGET), ('numpy', baseline_budget)):
        spec = tune_spec(parse_spec({**data, 'budget': budget}, 'tune at scale', TUNE_KEYS))
        with numpy_batch() if engine_name == 'numpy' else contextlib.nullcontext():
            start, cpu = time.perf_counter(), cpu_seconds()
            with engine(workers, None) as submit_all:
                result = tune(spec, submit_all, workers)
            # after the pool has ended: its workers' CPU time counts once they are reaped
            took, used = time.perf_counter() - start, cpu_seconds() - cpu
        rows[engine_name] = {'budget': budget, 'plants': result['tuning']['plants'],
                             'seconds': took, 'cpu_seconds': used,
                             'seconds_at_500': took * TUNE_BUDGET / budget,
                             'cost': result['cost'], 'baseline_cost': result['baseline_cost']}
    rows['speedup'] = rows['numpy']['seconds_at_500'] / rows['compiled']['seconds']
    rows['target_s'] = TUNE_TARGET
    return rows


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
    parser.add_argument('--baseline-calls', type=int, default=10)
    parser.add_argument('--tune-baseline-budget', type=int, default=50)
    parser.add_argument('--workers', type=int, default=default_workers())
    parser.add_argument('--skip-tune', action='store_true', help='no tuning at all')
    parser.add_argument('--skip-study', action='store_true',
                        help='no tuned-against-paper study (tuning at scale still timed)')
    parser.add_argument('--json', type=Path, default=Path('bench/results/bench_sweep.json'))
    args = parser.parse_args()
    result = {'load_average': os.getloadavg(), 'workers': args.workers,
              'commit': commit(), 'machine': machine()}
    s = result['speed'] = speed(args.runs, args.baseline_calls, args.workers, args.json.parent)
    print(f'speed: {s["runs"]} runs, {s["simulated_seconds"]:g} s simulated; simulate '
          f'(scalar) {s["simulate_per_call_s"]:.3f} s per call ({s["baseline_calls"]} timed)')
    for count, row in s['sweeps'].items():
        c, n = row['compiled'], row['numpy']
        verdict = 'meets' if c['realtime'] >= TARGET else 'misses'
        print(f'  {count} worker(s): compiled {c["seconds"]:.1f} s, {c["realtime"]:.0f}x real '
              f'time ({verdict} {TARGET:g}x); numpy batch {n["seconds"]:.1f} s, '
              f'{n["realtime"]:.0f}x; {row["speedup"]:.1f}x faster, CPU time '
              f'{row["cpu_speedup"]:.1f}x less; metrics agree to '
              f'{row["metrics_max_rel_difference"]:.1e} relative')
    if not args.skip_tune:
        t = result['tune_speed'] = tune_speed(args.workers, args.tune_baseline_budget)
        c, n = t['compiled'], t['numpy']
        print(f'tune at scale: {c["budget"]} gain sets x {c["plants"]} plants x 12 s: '
              f'compiled {c["seconds"]:.1f} s (target <= {TUNE_TARGET:g} s); numpy batch '
              f'{n["seconds_at_500"]:.0f} s (from {n["budget"]}); {t["speedup"]:.1f}x')
    i = result['identity'] = identity(args.workers)
    print(f'identity: {i["runs"]} runs; results.csv identical to workers 1: {i["identical"]}')
    if not (args.skip_tune or args.skip_study):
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
