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


class ClockHistory:
    """/clock values by the wall time they were sent or received: a step function of it."""

    def __init__(self) -> None:
        """Start with no /clock."""
        self._wall: list[int] = []
        self._sim: list[int] = []

    def add(self, wall_ns: int, sim_ns: int) -> None:
        """Note ``sim_ns`` from ``wall_ns`` on (a wall time before the last counts as it)."""
        if self._wall and wall_ns < self._wall[-1]:
            wall_ns = self._wall[-1]
        self._wall.append(wall_ns)
        self._sim.append(sim_ns)
        if len(self._wall) > 2 * CLOCK_HISTORY:
            del self._wall[:CLOCK_HISTORY]
            del self._sim[:CLOCK_HISTORY]

    def at(self, wall_ns: int) -> int | None:
        """Return the newest /clock [ns] noted at or before ``wall_ns``; None if none."""
        index = bisect_right(self._wall, wall_ns)
        return self._sim[index - 1] if index else None

    @property
    def first(self) -> int | None:
        """Return the oldest /clock kept [ns]; None before any."""
        return self._sim[0] if self._sim else None


def is_per_step(topic: str) -> bool:
    """Return True for a topic of :data:`PER_STEP_TOPICS` in any namespace."""
    return topic.rsplit('/', 1)[-1] in PER_STEP_TOPICS


class StepProgress:
    """
    A recorder's progress: the slowest of its per-step topics [ns].

    The slowest per-step topic (:data:`PER_STEP_TOPICS`, every leg's) is the progress, so a
    lock-step simulator pacing on it, and the runner waiting for the last step, wait for
    every such topic, not only for the one that came first. On sim time a topic's time is
    the sim time at which its newest message written was sent: the newest /clock *sent*
    before it (the publishers' ``source_timestamp``, one host's wall clock), not its log
    time, which maps the *receive* time. While a lost /clock sample waits for its resend,
    every other topic's messages are logged too early; were the last command before the
    simulator held for the recorder among them, its log time would hold the progress for
    good (no command comes while the simulator waits). The send times put it right as soon
    as the resend is in. On the wall clock a topic's time is its newest log time. A topic
    with no message yet does not count; a recorder of none of them reports its newest
    log time.
    """

    def __init__(self, sim_time: bool) -> None:
        """Start with nothing written; ``sim_time``: map the send times through /clock."""
        self.sim_time = sim_time
        self.newest: dict[str, int] = {}
        """Topic -> the log time [ns] of its newest message written."""
        self._sent: dict[str, int] = {}
        self._clocks = ClockHistory()   # by send time

    def clocks(self, sent_ns: list[int | None], sim_ns: list[int]) -> None:
        """Note /clock messages in order: ``sim_ns[i]`` sent at ``sent_ns[i]`` (wall [ns])."""
        for sent, sim in zip(sent_ns, sim_ns):
            if sent is not None:
                self._clocks.add(sent, sim)

    def wrote(self, topic: str, log_ns: int, sent_ns: int | None) -> None:
        """Note the newest message of ``topic`` written: its log time and send time [ns]."""
        self.newest[topic] = log_ns
        if sent_ns is not None:
            self._sent[topic] = sent_ns

    def time_of(self, topic: str) -> int | None:
        """Return the time [ns] ``topic`` is recorded through (None: no /clock sent before)."""
        sent = self._sent.get(topic)
        if not self.sim_time or sent is None:
            return self.newest[topic]
        sim = self._clocks.at(sent)
        return self._clocks.first if sim is None else sim   # first: sent before sim time began

    def at(self) -> int | None:
        """Return the progress [ns]; None before anything was written."""
        times = [self.time_of(topic) for topic in self.newest if is_per_step(topic)]
        per_step = [t for t in times if t is not None]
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
        self._clocks = ClockHistory()   # by receive time
        self._last: dict[object, int] = {}
        self._held: list[tuple[object, Any]] = []

    def on_clock(self, received_ns: int, sim_ns: int) -> None:
        """Note a /clock message: ``sim_ns`` is the clock's value from ``received_ns`` on."""
        self._clocks.add(received_ns, sim_ns)

    def log_ns(self, topic: object, received_ns: int,
               clock_now: Callable[[], int] = lambda: 0) -> int | None:
        """
        Return the log time [ns] of a message of ``topic`` received at ``received_ns``.

        On sim time, a message received before any /clock seen here takes ``clock_now()``
        (the node's own clock, which may have had a /clock this reader missed); None when
        that is 0 too (sim time has not started): the caller :meth:`hold` s the message.
        """
        if self.sim_time:
            t = self._clocks.at(received_ns)
            if t is None:
                t = clock_now()
                if t <= 0:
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
        start = self._clocks.first
        if start is None:
            start = fallback_ns
        if not self._held or start is None:
            return []
        held, self._held = self._held, []
        return [(topic, self._monotonic(topic, start), item) for topic, item in held]
