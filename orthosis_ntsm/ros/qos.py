# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""The QoS of the data topics, one definition for every node."""

import copy

from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions

DATA_DEPTH = 100
"""History depth of the 1 kHz data topics: 0.1 s of messages."""

DATA_QOS = QoSProfile(depth=DATA_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
"""
Reliable, keep last 100, volatile: joint_states, reference, current_command,
controller_state, human_torque and /clock (publisher side).

Reliable keep-last is only as reliable as the writer's history: a reader that falls more
than ``depth`` messages behind in receiving them loses the oldest ones. The recorder keeps
1000 in its own readers, so its executor may lag a second; in lock-step the simulator keeps
it within ``recorder_lead`` (0.25 s, below LOCKSTEP_DEPTH). A deeper writer history costs: with
1000 a writer spent milliseconds about once a second on it (its receive thread busy on an
ACKNACK) and the controller's ticks clustered late at that phase. Best-effort (sensor-data)
QoS would be wrong for a command, and transient-local would hand a late joiner a stale one.
"""

LOCKSTEP_DEPTH = 1000
"""History depth of the lock-step loop's writers: 1000 periods."""

LOCKSTEP_DATA_QOS = QoSProfile(depth=LOCKSTEP_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
"""
DATA_QOS with a writer history of 1000, for the publishers of a lock-step loop.

The simulator paces on the recorder's slowest per-step topic, up to ``recorder_lead`` (the
runner's 0.25 s) ahead, and the recorder takes in 10 ms batches: 1000 covers both. (When
the progress was the newest message on any topic, with 100 a starved recorder lost ten
samples of controller_state in a 3 s run.) The cost measured above is a real-time one;
lock-step has no deadline.
"""

PROGRESS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
"""recorder_progress: reliable, keep last 1 (only the newest value matters)."""


def overridable() -> QoSOverridingOptions:
    """
    Return rclpy's QoS overriding options for history, depth and reliability.

    A publisher or subscription created with them declares the read-only parameters
    ``qos_overrides./<topic>.<publisher|subscription>.<history|depth|reliability>``
    (the ROS 2 convention), so a user sets them at start, in a parameter file or with
    ``-p``; the defaults above stay in force otherwise. A best-effort (sensor-data)
    ``joint_states`` writer, as a ros2_control broadcaster may be configured, matches the
    controller once its subscription's reliability is set to ``best_effort``.
    """
    return QoSOverridingOptions.with_default_policies()


def own(qos: QoSProfile) -> QoSProfile:
    """
    Return a copy of ``qos`` for one overridable publisher or subscription.

    rclpy writes the QoS override parameters into the profile it is given: the module's
    shared profiles (``DATA_QOS``, ...) would carry one entity's override to every entity
    created after it in the process.
    """
    return copy.copy(qos)
