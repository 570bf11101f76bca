# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Check ``orthosis_experiment --param NODE.NAME:=VALUE`` against the nodes' parameter tables.

A value is read as rcl reads ``-p name:=value`` (YAML), then checked by the parameter's
ParamSpec, so a name or value the node would refuse is refused before any node starts.
"""

from __future__ import annotations

from typing import Iterable, Sequence

import yaml

from orthosis_ntsm.core.params import lookup
from orthosis_ntsm.core.params import ParamSpec
from orthosis_ntsm.errors import ParameterError

USE_SIM_TIME = ParamSpec('use_sim_time', False, '', 'rclpy: take time from /clock')
"""rclpy's own parameter, declared by every node."""

RECORDER_STORAGES = ('mcap', 'sqlite3')


def recorder_specs() -> tuple[ParamSpec, ...]:
    """Return bag_recorder's parameters as ParamSpecs (the node declares them itself)."""
    return (
        ParamSpec('output', '', '', 'bag folder'),
        ParamSpec('storage', 'mcap', '', 'rosbag2 storage plugin', choices=RECORDER_STORAGES),
        ParamSpec('topics', '', '', 'topics to record (a list)'),
        ParamSpec('poll_period', 0.1, 's', 'graph poll period', low=0.0, high=1e3,
                  low_open=True),
        ParamSpec('flush_period', 0.5, 's', 'flush period', low=0.0, high=1e3, low_open=True),
        ParamSpec('fsync', False, '', 'fsync after each flush'),
    )


def node_specs() -> dict[str, Sequence[ParamSpec]]:
    """Return ``{node key: specs}`` for the runner's four nodes."""
    from orthosis_ntsm.nodes import controller, simulator, trajectory
    return {'sim': simulator.SIM_PARAMS, 'controller': controller.SPECS,
            'trajectory': trajectory.SPECS, 'recorder': recorder_specs()}


def ros_value(text: str) -> object:
    """Return ``text`` as rcl reads a ``-p`` value: YAML, a bare word as a string."""
    try:
        return yaml.safe_load(text) if text.strip() else text
    except yaml.YAMLError:
        return text


def check_params(params: Iterable[tuple[str, str, str]],
                 tables: dict[str, Sequence[ParamSpec]] | None = None) -> None:
    """Raise ParameterError for the first ``(node, name, value)`` its node would refuse."""
    tables = node_specs() if tables is None else tables
    for node, name, text in params:
        specs = (*tables[node], USE_SIM_TIME)
        try:
            spec = lookup(specs, name)
            if spec.name == 'topics':
                if not isinstance(ros_value(text), list):
                    raise ParameterError(f'parameter {name!r} = {text!r} must be a list')
                continue
            spec.check(ros_value(text))
        except ParameterError as exc:
            raise ParameterError(f'--param {node}.{name}:={text}: {exc}') from None
