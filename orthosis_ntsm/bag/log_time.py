# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Per-message log times of a recorder: the time each message was received, on its clock.

rmw stamps every message with the wall time it was received (``received_timestamp`` of
rclpy's message info). On the wall clock that is the log time. On sim time it is mapped to
the sim time the recorder's clock read at that instant: the newest ``/clock`` received at
or before it (before the first, the node's clock). Either way the log times of a topic
never go back.
"""

from __future__ import annotations

from bisect import bisect_right
import struct
from typing import Callable

CLOCK_HISTORY = 20000
"""/clock samples kept for the mapping (20 s at 1 kHz; a batch is far shorter)."""


def leading_time_ns(data: bytes) -> int:
    """Return the builtin_interfaces/Time [ns] a CDR message starts with (Clock, Header)."""
    order = '<' if data[1] == 1 else '>'
    sec, nanosec = struct.unpack_from(order + 'iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def clock_sim_ns(data: bytes) -> int:
    """Return the time [ns] in a CDR-serialized rosgraph_msgs/Clock."""
    return leading_time_ns(data)


class ReceiveClock:
    """Log times from receive times; on sim time, through the /clock messages received."""

    def __init__(self, sim_time: bool) -> None:
        """Map onto sim time when ``sim_time``, else log the wall receive time."""
        self.sim_time = sim_time
        self._received: list[int] = []
        self._sim: list[int] = []
        self._last: dict[object, int] = {}

    def on_clock(self, received_ns: int, sim_ns: int) -> None:
        """Note a /clock message: ``sim_ns`` is the clock's value from ``received_ns`` on."""
        if self._received and received_ns < self._received[-1]:
            received_ns = self._received[-1]
        self._received.append(received_ns)
        self._sim.append(sim_ns)
        if len(self._received) > 2 * CLOCK_HISTORY:
            del self._received[:CLOCK_HISTORY]
            del self._sim[:CLOCK_HISTORY]

    def log_ns(self, topic: object, received_ns: int,
               clock_now: Callable[[], int] = lambda: 0) -> int:
        """
        Return the log time [ns] of a message of ``topic`` received at ``received_ns``.

        On sim time, a message received before any /clock seen here takes ``clock_now()``
        (the node's own clock, which may have had a /clock this reader missed).
        """
        if self.sim_time:
            index = bisect_right(self._received, received_ns)
            t = self._sim[index - 1] if index else clock_now()
        else:
            t = received_ns
        last = self._last.get(topic)
        if last is not None and t < last:
            t = last
        self._last[topic] = t
        return t
