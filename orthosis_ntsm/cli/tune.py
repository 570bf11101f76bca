# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""``orthosis_tune SPEC.yaml --out DIR``: robust tuning of one law's gains (CMA-ES)."""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
from typing import Sequence

from orthosis_ntsm.analysis.sweep import default_workers, engine
from orthosis_ntsm.analysis.sweep_spec import load_spec
from orthosis_ntsm.analysis.tune import tune, TUNE_KEYS, tune_spec
from orthosis_ntsm.analysis.tune_report import write_gains, write_report
from orthosis_ntsm.cli.common import print_json, run_tool


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser."""
    parser = argparse.ArgumentParser(
        prog='orthosis_tune',
        description='Tune one law\'s gains over the plants of a sweep spec with CMA-ES; '
                    'write DIR/gains.yaml (for --params-file) and DIR/report.md, print '
                    '{law, gains, cost, baseline_cost}.')
    parser.add_argument('spec', type=Path, help='sweep spec with one law and a budget')
    parser.add_argument('--out', type=Path, required=True, help='output folder')
    parser.add_argument('--workers', type=int, default=None,
                        help=f'local worker processes (default: all cores, here '
                             f'{default_workers()})')
    parser.add_argument('--scheduler', metavar='ADDRESS', help='run on this Dask cluster')
    parser.add_argument('--json', action='store_true', help='print the result as JSON')
    return parser


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        parser.error(f'--workers {args.workers} must be >= 1')
    spec = tune_spec(load_spec(args.spec, TUNE_KEYS))
    workers = default_workers() if args.workers is None else args.workers
    from tqdm import tqdm
    with engine(workers, args.scheduler) as submit_all, \
            tqdm(total=spec.budget, unit='gain set', file=sys.stderr, disable=None,
                 desc='tune') as bar:
        result = tune(spec, submit_all, workers, bar.update)
    args.out.mkdir(parents=True, exist_ok=True)
    write_gains(args.out / 'gains.yaml', result, str(args.spec))
    report = write_report(args.out, result, str(args.spec))
    summary = {'law': result['law'], 'gains': result['gains'], 'cost': result['cost'],
               'baseline_cost': result['baseline_cost']}
    if args.json:
        print_json(summary)
    else:
        print(f'{result["law"]}: cost {result["cost"]:.4g} (paper gains '
              f'{result["baseline_cost"]:.4g}); held out {result["held_out"]["tuned"]["cost"]:.4g}'
              f' (paper {result["held_out"]["paper"]["cost"]:.4g}); {args.out / "gains.yaml"}, '
              f'{report}')
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point."""
    return run_tool(_main, argv)


if __name__ == '__main__':
    sys.exit(main())
