# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Per-message log times of a recorder: the time each message was received, on its clock.

rmw stamps every message with the wall time it was received (``received_timestamp`` of
rclpy's message info). On the wall clock that is the log time. On sim time it is mapped to
the sim time the recorder's clock read at that instant: the newest ``/clock`` received at
or before it (before the first, the node's clock). A message received before sim time has
started (no ``/clock`` yet and the node's clock at 0) is held and logged at the first
``/clock``, as a lock-step simulator publishes its first joint state just before it: a bag
then starts where sim time starts, not at 0. Either way the log times of a topic never go
back.
"""

from __future__ import annotations

from bisect import bisect_right
from itertools import accumulate
from itertools import chain
import struct
from typing import Any, Callable

from orthosis_ntsm.core.topics import CONTROLLER_STATE
from orthosis_ntsm.core.topics import CURRENT_COMMAND
from orthosis_ntsm.core.topics import HUMAN_TORQUE
from orthosis_ntsm.core.topics import JOINT_STATES

PER_STEP_TOPICS = (JOINT_STATES, HUMAN_TORQUE, CURRENT_COMMAND, CONTROLLER_STATE)
"""
The topics with one message per lock-step control period, by their last name component.

``reference`` (100 Hz, ahead of the clock), ``/clock`` (repeated after a stall) and
``/diagnostics`` are not per step, so they do not count in :class:`StepProgress`.
"""

CLOCK_HISTORY = 20000
"""/clock samples kept for the mapping (20 s at 1 kHz; a batch is far shorter)."""


def leading_time_ns(data: bytes) -> int:
    """Return the builtin_interfaces/Time [ns] a CDR message starts with (Clock, Header)."""
    order = '<' if data[1] == 1 else '>'
    sec, nanosec = struct.unpack_from(order + 'iI', data, 4)
    return sec * 1_000_000_000 + nanosec


PROGRESS_IDLE = 5.0
"""
Wall seconds after which a per-step topic with no new message stops holding the progress.

A message is logged at the newest /clock received before it, so while a lost /clock sample
waits for its resend every other topic's messages are logged too early. If the last command
before the simulator held for the recorder was among them, the progress would never move
again (the simulator waits for it, and no command comes while it waits). A resend comes
within Fast DDS' heartbeat period (3 s); a topic still silent after this long is taken as
caught up.
"""


def is_per_step(topic: str) -> bool:
    """Return True for a topic of :data:`PER_STEP_TOPICS` in any namespace."""
    return topic.rsplit('/', 1)[-1] in PER_STEP_TOPICS


class StepProgress:
    """
    A recorder's progress: the oldest of its per-step topics' newest log times [ns].

    The slowest per-step topic (:data:`PER_STEP_TOPICS`, every leg's) is the progress, so a
    lock-step simulator pacing on it, and the runner waiting for the last step, wait for
    every such topic, not only for the one that came first. A topic with no message yet, or
    none for :data:`PROGRESS_IDLE` wall seconds, does not count; a recorder of none of them
    reports its newest log time.
    """

    def __init__(self, idle: float = PROGRESS_IDLE) -> None:
        """Start with nothing written."""
        self.idle = idle
        self.newest: dict[str, int] = {}
        """Topic -> the log time [ns] of its newest message written."""
        self._written_at: dict[str, float] = {}

    def wrote(self, topic: str, log_ns: int, wall: float) -> None:
        """Note the log time [ns] of the newest message of ``topic``, written at ``wall`` [s]."""
        self.newest[topic] = log_ns
        self._written_at[topic] = wall

    def at(self, wall: float) -> int | None:
        """Return the progress [ns] at wall time ``wall`` [s]; None before anything was written."""
        per_step = [t for topic, t in self.newest.items() if is_per_step(topic)
                    and wall - self._written_at[topic] < self.idle]
        if per_step:
            return min(per_step)
        return max(self.newest.values(), default=None)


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
        self._held: list[tuple[object, Any]] = []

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
               clock_now: Callable[[], int] = lambda: 0) -> int | None:
        """
        Return the log time [ns] of a message of ``topic`` received at ``received_ns``.

        On sim time, a message received before any /clock seen here takes ``clock_now()``
        (the node's own clock, which may have had a /clock this reader missed); None when
        that is 0 too (sim time has not started): the caller :meth:`hold` s the message.
        """
        if self.sim_time:
            index = bisect_right(self._received, received_ns)
            t = self._sim[index - 1] if index else clock_now()
            if not index and t <= 0:
                return None
        else:
            t = received_ns
        return self._monotonic(topic, t)

    def log_batch(self, topic: object, received_ns: list[int], rows: list[Any],
                  clock_now: Callable[[], int] = lambda: 0) -> tuple[list[int], list[Any]]:
        """
        Return the log times of a batch of ``topic`` received at ``received_ns``, and its rows.

        As :meth:`log_ns` one by one; ``rows[i]`` is message i's item. A message with no
        time yet is held (:meth:`hold`, its row the item) and left out of both lists.
        """
        if self.sim_time:
            logs = [self.log_ns(topic, t, clock_now) for t in received_ns]
            if None not in logs:
                return logs, rows   # type: ignore[return-value]
            for log, row in zip(logs, rows):
                if log is None:
                    self.hold(topic, row)
            kept = [(log, row) for log, row in zip(logs, rows) if log is not None]
            return [log for log, _ in kept], [row for _, row in kept]
        last = self._last.get(topic)
        times = list(accumulate(
            received_ns if last is None else chain((last,), received_ns), max))
        if last is not None:
            del times[0]
        if times:
            self._last[topic] = times[-1]
        return times, rows

    def clock_batch(self, topic: object, received_ns: list[int], sim_ns: list[int],
                    ) -> list[int]:
        """Note /clock messages in order (:meth:`on_clock`); return each one's log time."""
        logs = []
        for received, sim in zip(received_ns, sim_ns):
            self.on_clock(received, sim)
            logs.append(self.log_ns(topic, received))
        return logs

    def _monotonic(self, topic: object, t: int) -> int:
        last = self._last.get(topic)
        if last is not None and t < last:
            t = last
        self._last[topic] = t
        return t

    def hold(self, topic: object, item: Any) -> None:
        """Keep ``item``, a message of ``topic`` log_ns had no time for, for the first clock."""
        self._held.append((topic, item))

    def release(self, fallback_ns: int | None = None) -> list[tuple[object, int, Any]]:
        """
        Return the held (topic, log time, item), logged at the first /clock, and forget them.

        Before any /clock, nothing is released unless ``fallback_ns`` is given (a recorder
        closing with no /clock ever received logs them there).
        """
        if not self._held or (not self._sim and fallback_ns is None):
            return []
        start = self._sim[0] if self._sim else fallback_ns
        held, self._held = self._held, []
        return [(topic, self._monotonic(topic, start), item) for topic, item in held]
