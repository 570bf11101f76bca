# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""The experiment manifest (DIR/manifest.json) and the end-of-run metrics summary."""

from __future__ import annotations

import argparse
import datetime
import json
import math
from pathlib import Path
import subprocess
from typing import Any, Callable, Sequence

import orthosis_ntsm
from orthosis_ntsm.core.params import CONTROLLER_PARAMS, defaults


def git_describe() -> str:
    """Return ``git describe --always --dirty --tags`` of the source tree, or 'unknown'."""
    here = Path(orthosis_ntsm.__file__).resolve().parent.parent
    try:
        done = subprocess.run(['git', '-C', str(here), 'describe', '--always', '--dirty',
                               '--tags'], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return 'unknown'
    return done.stdout.strip() if done.returncode == 0 and done.stdout.strip() else 'unknown'


def sensing_of(scenario: Any, params: Sequence[tuple[str, str, str]]) -> dict[str, Any]:
    """
    Return what the controller was given: the sensor, and where its velocity came from.

    ``params`` are the runner's ``(node, name, value)`` overrides; without one the
    controller estimates velocity with its default estimator, unless sensing is ideal.
    """
    given = {name: value for key, name, value in params if key == 'controller'}
    estimate = given.get('estimate_velocity', 'false' if scenario.encoder.ideal else 'true')
    source = (given.get('velocity_estimator', defaults(CONTROLLER_PARAMS)['velocity_estimator'])
              if estimate.lower() == 'true' else 'joint_states')
    return {**scenario.sensing(), 'controller_velocity': source}


def start_manifest(args: argparse.Namespace, scenario: Any, duration: float,
                   domain_id: int) -> dict[str, Any]:
    """Return the manifest fields known before the run starts."""
    path = Path(scenario.source).resolve() if scenario.source else None
    return {
        'scenario': {
            'name': scenario.name,
            'path': str(path) if path else None,
            'content': path.read_text(encoding='utf-8') if path else None,
        },
        'mode': args.mode,
        'duration': duration,
        'controller': args.controller,
        'sensing': sensing_of(scenario, args.param),
        'namespace': args.namespace or '/',
        'params_cli': [f'{key}.{name}:={value}' for key, name, value in args.param],
        'rt_priority': args.rt_priority,
        'cpu_affinity': dict(args.cpu_affinity),
        'version': orthosis_ntsm.__version__,
        'git_describe': git_describe(),
        'domain_id': domain_id,
        'start_time': datetime.datetime.now(datetime.timezone.utc).isoformat(),
    }


def _json_ready(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {str(k): _json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_ready(v) for v in obj]
    if hasattr(obj, 'tolist'):
        return _json_ready(obj.tolist())
    return obj


def write(path: Path, manifest: dict[str, Any]) -> None:
    """Write ``manifest`` as indented JSON (NaN and inf become null)."""
    path.write_text(json.dumps(_json_ready(manifest), indent=2) + '\n', encoding='utf-8')


def summary(bag: Path, scenario: Any) -> dict[str, Any]:
    """Return the tracking metrics of the run in ``bag`` (from the bag helper and metrics)."""
    from orthosis_ntsm.bag.reader import read_series
    from orthosis_ntsm.core.metrics import tracking_metrics
    import numpy as np

    series = read_series(bag, ['joint_states', 'reference', 'current_command'])
    joint, ref, cmd = series['joint_states'], series['reference'], series['current_command']
    t = joint.stamp
    theta_d = np.interp(t, ref.stamp, ref.fields['position'])
    e = theta_d - joint.fields['position']
    current = cmd.fields['data']
    t_cmd = np.linspace(t[0], t[-1], len(current)) if len(current) else t[:0]
    metrics = tracking_metrics(t, e, np.interp(t, t_cmd, current), windows=scenario.windows)
    return metrics


def print_summary(bag: Path, scenario: Any, log: Callable[[str], None]) -> dict | None:
    """Print max/RMS error and RMS current of the run; return the metrics or None."""
    try:
        metrics = summary(bag, scenario)
    except Exception as exc:  # the summary is a courtesy: never fail a finished run on it
        log(f'no metrics summary: {type(exc).__name__}: {exc}')
        return None
    log(f'metrics: max |e| = {metrics["max_error"]:.4f} rad, RMS e = '
        f'{metrics["rms_error"]:.4f} rad, RMS current = {metrics["rms_current"]:.3f} A, '
        f'peak current = {metrics["peak_current"]:.3f} A')
    return metrics
