# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
``make demo``: the paper's dummy experiment on the ROS graph, scored, plus Fig. 15.

1. ``orthosis_experiment`` runs the dummy scenario on the four-node graph in lock-step
   and leaves a bag and a manifest;
2. ``orthosis_score`` scores that bag and writes the paper's figures and a report;
3. the comparison scenario runs offline for P, PI, PD, PID and NTSM (Figs. 14-15), and
   the NTSM / PID ratio of the RMS error after the transient is printed.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
from typing import Sequence

from orthosis_ntsm.analysis import plots
from orthosis_ntsm.cli.compare import LAWS as ORDER
from orthosis_sim.closed_loop import simulate


def run_module(module: str, *args: str, capture: bool = False) -> subprocess.CompletedProcess:
    """Run ``python -m module args`` with this interpreter; raise on failure."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.run([sys.executable, '-m', module, *args], env=env, text=True,
                          stdout=subprocess.PIPE if capture else None)
    if proc.returncode != 0:
        raise SystemExit(f'demo: {module} failed with exit code {proc.returncode}')
    return proc


def comparison_table(out: Path, duration: float) -> dict[str, dict]:
    """Run the comparison scenario offline for every law; write Figs. 14-15 and a table."""
    runs = {law: simulate('comparison', law, duration=duration) for law in ORDER}
    scores = {law: r.metrics() for law, r in runs.items()}
    plots.comparison(out / 'fig15_comparison.png',
                     [(law, scores[law]['max_error'], scores[law]['rms_error']) for law in ORDER])
    first = runs['ntsm']
    plots.overlay(out / 'fig14_positions.png', first.t, first.theta_d,
                  [(law, r.t, r.theta) for law, r in runs.items()])
    lines = ['| controller | Max e [rad] | RMS e [rad] | RMS e after 5 s [rad] | '
             'RMS current [A] |', '|---|---|---|---|---|']
    for law in ORDER:
        m = scores[law]
        lines.append(f'| {law.upper()} | {m["max_error"]:.4f} | {m["rms_error"]:.4f} | '
                     f'{m["rms_error_after_transient"]:.4f} | {m["rms_current"]:.2f} |')
    (out / 'fig15_table.md').write_text('\n'.join(lines) + '\n')
    print('\n'.join(lines))
    return scores


def main(argv: Sequence[str] | None = None) -> int:
    """Run the demo."""
    parser = argparse.ArgumentParser(prog='orthosis_demo', description=__doc__.strip())
    parser.add_argument('--out', type=Path, default=Path('demo_out'))
    parser.add_argument('--duration', type=float, default=20.0, help='seconds per run')
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    run_dir = args.out / 'dummy_lockstep'
    shutil.rmtree(run_dir, ignore_errors=True)     # the demo's own previous run
    print(f'== 1. dummy scenario on the ROS graph, lock-step, {args.duration:g} s')
    run_module('orthosis_ntsm.cli.experiment', '--scenario', 'dummy', '--mode', 'lockstep',
               '--duration', str(args.duration), '--out', str(run_dir))
    print(f'\n== 2. scores of {run_dir / "bag"}')
    proc = run_module('orthosis_ntsm.cli.score', str(run_dir), '--json',
                      '--out', str(args.out / 'dummy_report'), capture=True)
    score = json.loads(proc.stdout)
    score.update(score.get('bounds') or {})
    for key in ('max_error', 'rms_error', 'rms_error_after_transient', 'reach_time',
                'reach_time_bound', 'settle_time', 'settle_time_bound', 'boundary_time',
                'residual_mean_error', 'residual_max_error', 'settle_times', 'rms_current',
                'peak_current', 'chattering'):
        value = score.get(key)
        text = 'n/a' if value is None else f'{value:.4g}' if isinstance(value, float) else value
        print(f'  {key:>26}: {text}')
    for name, ok in (('reaching', score.get('reach_within_bound')),
                     ('settling', score.get('settle_within_bound'))):
        print(f'  {name} time within its bound: {"yes" if ok else "no" if ok is False else "n/a"}')
    print(f'  figures and report.md in {args.out / "dummy_report"}')
    print(f'\n== 3. Fig. 15 comparison (subject #1, no effort), offline, {args.duration:g} s')
    scores = comparison_table(args.out, args.duration)
    ratio = scores['ntsm']['rms_error_after_transient'] / scores['pid'][
        'rms_error_after_transient']
    print(f'\nNTSM / PID RMS error after the transient: {ratio:.3f} '
          f'(PID is {1 / ratio:.1f}x larger)')
    print(f'figures: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
