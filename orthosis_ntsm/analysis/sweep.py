# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Run a sweep's runs in batches on a local process pool or a Dask cluster, and keep them.

Each batch is simulated by ``orthosis_sim.batch.simulate_batch``, whose runs do not depend
on their batch mates, so the results are the same whatever the batching, the number of
workers or the engine. Rows are appended to ``results.csv`` as batches finish; run again,
a sweep skips the runs already there, and at the end the file is rewritten in run order.
"""

from __future__ import annotations

from concurrent.futures import as_completed
from concurrent.futures import ProcessPoolExecutor
import contextlib
import csv
from dataclasses import fields
import math
import os
from pathlib import Path
import signal
import sys
from typing import Callable, Iterator, Sequence

import numpy as np
from orthosis_ntsm.analysis.sweep_spec import ESTIMATOR_AXIS
from orthosis_ntsm.analysis.sweep_spec import Run
from orthosis_ntsm.core.bounds import Bounds
from orthosis_ntsm.errors import SpecError
from orthosis_sim import batch_kernel
from orthosis_sim.batch import Case
from orthosis_sim.batch import simulate_batch
from orthosis_sim.batch import warm_up

METRICS = ('rms_error', 'max_error', 'rms_error_after_transient', 'reach_time',
           'settle_time', 'rms_current', 'peak_current', 'chattering')
"""Per-run scores, named as ``orthosis_simulate --json`` names them."""
BOUND_METRICS = tuple(f.name for f in fields(Bounds))
WINDOW_METRICS = ('max_error', 'rms_error')
CONNECT_TIMEOUT = '10s'
"""How long to wait for a Dask scheduler before giving up."""
MAX_BATCH = 1000
"""Runs per batch at most: numpy's per-call cost is paid once per batch (doc/sweeps.md)."""
BATCH_BYTES = 1 << 30
"""Memory a batch's recorded series may take: long runs make smaller batches."""
COMPILED_BATCH = 48
"""Runs per batch at most on the compiled loop: its cost is per run, so small batches
spread the work evenly over the workers."""
BYTES_PER_STEP = 8 * 8
"""Float64 values a run keeps per control period: 5 recorded series, 2 noise tables, 1 spare."""


def flat_metrics(scores: dict) -> dict[str, object]:
    """Return a run's scores as flat columns (``windows.0.rms_error``, ...)."""
    row = {name: scores[name] for name in METRICS + BOUND_METRICS}
    for i, window in enumerate(scores['windows']):
        for name in WINDOW_METRICS:
            row[f'windows.{i}.{name}'] = window[name]
    return row


def run_cases(cases: Sequence[Case]) -> list[dict[str, object]]:
    """Simulate ``cases`` together and return each one's flat metrics (a worker's task)."""
    return [flat_metrics(result.metrics()) for result in simulate_batch(cases)]


def columns(spec_axes: Sequence[str], runs: Sequence[Run]) -> list[str]:
    """Return the header of results.csv for these runs."""
    windows = max((len(r.case.scenario.windows) for r in runs), default=0)
    return (['run', 'scenario', 'law', *spec_axes, 'sample', 'seed', *METRICS,
             *BOUND_METRICS]
            + [f'windows.{i}.{name}' for i in range(windows) for name in WINDOW_METRICS])


def batches(pending: Sequence[int], cases: Sequence[Case], workers: int) -> list[list[int]]:
    """Split the pending case indices into batches of one law and length each."""
    groups: dict[tuple, list[int]] = {}
    for i in pending:
        case = cases[i]
        groups.setdefault((case.law == 'ntsm', case.steps), []).append(i)
    share = math.ceil(len(pending) / max(1, workers))
    compiled = batch_kernel.enabled()
    out = []
    for (_, steps), members in groups.items():
        size = max(1, min(MAX_BATCH, share, BATCH_BYTES // (BYTES_PER_STEP * max(1, steps))))
        if compiled:
            size = min(size, COMPILED_BATCH)
            # as many batches as a multiple of the workers, of equal sizes: no worker
            # idles at the end of a tuning generation while another runs a full batch
            count = math.ceil(len(members) / size)
            count = math.ceil(count / max(1, workers)) * max(1, workers)
            size = math.ceil(len(members) / min(count, len(members)))
        out += [members[k:k + size] for k in range(0, len(members), size)]
    return out


DASK_MISSING = ('a Dask cluster (--scheduler) needs Dask, which is not installed: '
                'pip install "dask[distributed]"')
"""The error when the cluster path is asked for without Dask (an optional dependency)."""


def require_dask() -> None:
    """Raise SpecError with the pip command unless Dask's distributed client imports."""
    try:
        import distributed  # noqa: F401  (only the cluster path needs it)
    except ImportError:
        raise SpecError(DASK_MISSING) from None


@contextlib.contextmanager
def engine(workers: int, scheduler: str | None) -> Iterator[Callable]:
    """
    Yield ``submit_all(function, argument lists)``, an iterator of (index, result).

    One worker runs in this process; more run in a process pool; a scheduler address
    sends the work to that Dask cluster.
    """
    if scheduler:
        require_dask()
        from distributed import as_completed as dask_completed
        from distributed import Client
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SpecError(f'cannot reach the Dask scheduler {scheduler!r}: {exc}') from None
        with client:
            def submit_dask(function, arguments):
                futures = client.map(function, arguments, pure=False)
                index = {f.key: i for i, f in enumerate(futures)}
                for future in dask_completed(futures):
                    yield index[future.key], future.result()
            yield submit_dask
        return
    if workers <= 1:
        yield lambda function, arguments: ((i, function(a)) for i, a in enumerate(arguments))
        return
    with ProcessPoolExecutor(max_workers=workers, initializer=_quiet_on_interrupt) as pool:
        def submit_pool(function, arguments):
            # The workers start on the first submit; they take Ctrl-C once they can end
            # quietly (a signal blocked here stays pending in them until then).
            blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            try:
                futures = {pool.submit(function, a): i for i, a in enumerate(arguments)}
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
            interrupted = False
            try:
                for future in as_completed(futures):
                    yield futures[future], future.result()
            except KeyboardInterrupt:
                # The workers end on the same Ctrl-C and the pool cleans up after them;
                # cancelling their futures now races it (InvalidStateError, Python 3.11).
                interrupted = True
                raise
            finally:
                if not interrupted:
                    for future in futures:
                        future.cancel()
        yield submit_pool


def _quiet_on_interrupt() -> None:
    """Make a worker end silently on Ctrl-C; the main process says what was kept."""
    signal.signal(signal.SIGINT, lambda *_: os._exit(130))
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def run_all(cases: Sequence[Case], submit_all: Callable,
            workers: int) -> list[dict[str, object]]:
    """Return the flat metrics of every case, in order, on an open ``engine``."""
    warm_up(cases[:1])
    parts = batches(range(len(cases)), cases, workers)
    out: list[dict[str, object]] = [{}] * len(cases)
    for k, metrics in submit_all(run_cases, [[cases[i] for i in p] for p in parts]):
        for i, m in zip(parts[k], metrics):
            out[i] = m
    return out


def default_workers() -> int:
    """Return the number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _format(value: object) -> str:
    if value is None:
        return ''
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def run_row(run: Run, index: int, metrics: dict[str, object]) -> dict[str, object]:
    """Return the results.csv row of one finished run."""
    return {'run': index, 'scenario': run.scenario, 'law': run.law, **dict(run.values),
            'sample': run.sample, 'seed': run.seed, **metrics}


def read_done(path: Path, header: list[str], runs: Sequence[Run]) -> dict[int, dict]:
    """Return the complete rows of an earlier attempt at the same sweep, by run index."""
    if not path.exists():
        return {}
    with path.open(newline='', encoding='utf-8') as stream:
        reader = csv.DictReader(stream)
        if reader.fieldnames is None:
            return {}   # an empty file holds no runs
        if reader.fieldnames != header:
            raise SpecError(f'{path} holds another sweep (its columns differ); give another '
                            '--out or remove it')
        rows = list(reader)
    keys = {run.key: i for i, run in enumerate(runs)}
    axes = [name for name, _ in runs[0].values] if runs else []
    done = {}
    for line, row in enumerate(rows, 2):
        if None in row.values() or None in row:
            continue
        values = ','.join(f'{name}={_parse(row[name], path, line, name)!r}' for name in axes)
        i = keys.get(f'{row["scenario"]}|{row["law"]}|{values}|{row["sample"]}')
        if i is not None:
            done[i] = {**row, 'run': i}
    return done


def _parse(text: str, path: Path, line: int, name: str) -> object:
    if name == ESTIMATOR_AXIS:
        return text
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        raise SpecError(f'{path}: line {line}: {name} = {text!r} is not a number; fix or '
                        'remove the file, or give another --out') from None


def write_rows(path: Path, header: list[str], rows: Sequence[dict]) -> None:
    """Write ``rows`` as the whole of results.csv (atomically)."""
    tmp = path.with_suffix('.csv.tmp')
    with tmp.open('w', newline='', encoding='utf-8') as stream:
        writer = csv.DictWriter(stream, header)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _format(row.get(k)) if not isinstance(row.get(k), str)
                             else row[k] for k in header})
    os.replace(tmp, path)


def run_sweep(runs: Sequence[Run], axes: Sequence[str], out: Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True) -> dict[str, object]:
    """Run what is not yet in ``out/results.csv`` and return counts and the rows (as text)."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / 'results.csv'
    header = columns(axes, runs)
    done = read_done(path, header, runs)
    write_rows(path, header, [done[i] for i in sorted(done)])
    pending = [i for i in range(len(runs)) if i not in done]
    workers = default_workers() if workers is None else workers
    parts = batches(pending, [run.case for run in runs], workers)
    warm_up([runs[i].case for i in pending[:1]])
    bar = _progress(len(runs), len(done), progress)
    try:
        with engine(workers, scheduler) as submit_all, \
                path.open('a', newline='', encoding='utf-8') as stream:
            writer = csv.DictWriter(stream, header)
            arguments = [[runs[i].case for i in part] for part in parts]
            for k, metrics in submit_all(run_cases, arguments):
                rows = [run_row(runs[i], i, m) for i, m in zip(parts[k], metrics)]
                rows = [{key: _format(row.get(key)) for key in header}   # once, kept for the end
                        for row in rows]
                writer.writerows(rows)
                stream.flush()
                for i, row in zip(parts[k], rows):
                    done[i] = row
                bar.update(len(rows))
    finally:
        bar.close()
    ordered = [done[i] for i in range(len(runs))]
    write_rows(path, header, ordered)
    return {'runs': len(runs), 'ran': len(pending), 'skipped': len(runs) - len(pending),
            'results': str(path), 'rows': ordered}


def _progress(total: int, initial: int, enabled: bool):
    """Return a tqdm bar on stderr (drawn only on a terminal)."""
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, unit='run', file=sys.stderr,
                disable=None if enabled else True, desc='sweep')
