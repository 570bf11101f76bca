# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""The QoS of the data topics, one definition for every node."""

from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy

DATA_DEPTH = 100
"""History depth of the 1 kHz data topics: 0.1 s of messages."""

DATA_QOS = QoSProfile(depth=DATA_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
"""
Reliable, keep last 100, volatile: joint_states, reference, current_command,
controller_state, human_torque and /clock (publisher side).

Reliable keep-last is only as reliable as the writer's history: a reader that falls more
than ``depth`` messages behind in receiving them loses the oldest ones (with depth 10 the
recorder lost 9 in a row in one of four lock-step runs). The recorder keeps 1000 in its
own readers, so its executor may lag a second; in lock-step the simulator keeps it within
``recorder_lead`` (80 ms, below this depth). It was 1000 here too, but with 1000 a writer
spent milliseconds about once a second on its history (its receive thread busy 2.5-4 ms
on a 124-byte ACKNACK, in strace and a thread sampler): the controller's ticks clustered
more than a period late at that phase, 40-50 times in 30 s; with 100 the cluster went,
and lock-step bags stayed complete (14 runs). Best-effort (sensor-data) QoS would be wrong
for a command, and transient-local would hand a late joiner a stale one.
"""

PROGRESS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
"""recorder_progress: reliable, keep last 1 (only the newest value matters)."""
