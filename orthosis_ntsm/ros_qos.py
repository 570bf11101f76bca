# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""The QoS of the data topics, one definition for every node."""

from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy

DATA_DEPTH = 1000
"""History depth of the 1 kHz data topics: one second of messages."""

DATA_QOS = QoSProfile(depth=DATA_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
"""
Reliable, keep last 1000, volatile: joint_states, reference, current_command,
controller_state, human_torque and /clock (publisher side).

Reliable keep-last is only as reliable as the writer's history: a reader that stalls for
longer than ``depth`` messages (the recorder writing a chunk on a loaded machine) loses
the oldest ones. With depth 10 the recorder lost 9 consecutive messages in one of four
lock-step runs; a second of history covers any stall it survives. Best-effort
(sensor-data) QoS would be wrong for a command, and transient-local would hand a late
joiner a stale one.
"""

PROGRESS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
"""recorder_progress: reliable, keep last 1 (only the newest value matters)."""
