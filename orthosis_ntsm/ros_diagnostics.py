# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""Build and read the ``/diagnostics`` messages (diagnostic_msgs/DiagnosticArray) of the nodes."""

from __future__ import annotations

from typing import Iterable

from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from rclpy.node import Node

DIAGNOSTICS = '/diagnostics'
"""The ROS-wide diagnostics topic (absolute, as diagnostic_aggregator expects)."""

OK = 0
WARN = 1
ERROR = 2


def status_array(node: Node, part: str, level: int, message: str, hardware_id: str,
                 values: Iterable[tuple[str, object]]) -> DiagnosticArray:
    """Return a one-status array named ``'<node fqn>: <part>'``, stamped with node time."""
    status = DiagnosticStatus(
        level=bytes([level]), name=f'{node.get_fully_qualified_name()}: {part}',
        message=message, hardware_id=hardware_id,
        values=[KeyValue(key=key, value=str(value)) for key, value in values])
    array = DiagnosticArray(status=[status])
    array.header.stamp = node.get_clock().now().to_msg()
    return array


def values_of(status: DiagnosticStatus) -> dict[str, str]:
    """Return a status's key/value pairs as a dict."""
    return {item.key: item.value for item in status.values}
