# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
When the simulator node steps its plant: the rules without ROS.

- :class:`RecorderPacing` (lock-step): a command is held while the recorder is more than
  ``lead_ns`` of sim time behind, and the held ones are stepped in order once it catches
  up, so the bag never loses a message however slow the recorder is.
- :class:`CommandHold` (real time): the amplifier's zero-order hold, with zero current
  once no command came for ``timeout`` wall seconds.
- :func:`periods_due` (real time): how many whole control periods the wall clock is ahead
  of the plant, with a cap so a long pause is skipped rather than integrated.
- :class:`CommandSource`: no command is applied while more than one node publishes
  ``current_command``.
- :class:`SharedClock` (lock-step): the /clock a simulator publishes; with several legs the
  one that owns /clock moves it only once every leg's simulator reached the same state time.

Times on the wall are ``time.monotonic()`` seconds passed in by the node.
"""

from __future__ import annotations

from collections import deque
import math

from orthosis_ntsm.core.watchdog import CommandPublishers
from orthosis_ntsm.errors import ParameterError

CATCH_UP_LIMIT = 1000
"""Real time: at most this many control periods are integrated in one tick."""


RECORDER_WAIT_TIMEOUT = 1.0
"""
Wall seconds without recorder_progress after which a held command is reported (once a wait).

Lock-step never steps on without the recorder: a recorder slower than the loop, or not yet
connected, holds the loop, so the bag loses nothing. A dead recorder is the runner's to see.
"""

Note = tuple[int, str]
"""A line for the node to log: (0 info or 1 warning, text)."""


def clock_peers(text: str) -> tuple[str, ...]:
    """Return the peer topics of the ``clock_peers`` parameter (comma-separated; '' = none)."""
    return tuple(name.strip() for name in text.split(',') if name.strip())


class SharedClock:
    """
    Lock-step: the /clock a simulator publishes; with peers, the oldest state time of all legs.

    One simulator owns /clock; it hears its own state times (:meth:`own`) and those of its
    peers (:meth:`report`: the stamps of their joint_states). /clock moves to the minimum
    over all legs, and only forward, so every leg's controller ticks at t only once every
    leg's plant is at t: the legs step together, each with exactly the steps of a
    single-leg run. Without peers /clock is the simulator's own state time.
    """

    def __init__(self, peers: tuple[str, ...] = ()) -> None:
        """Start with no time from ``peers`` (their names; the owner is ``''``)."""
        if '' in peers or len(set(peers)) != len(peers):
            raise ParameterError(f'clock_peers must be distinct non-empty topics, got {peers!r}')
        self.peers = peers
        self.times: dict[str, int | None] = {'': None, **dict.fromkeys(peers)}
        self.clock_ns: int | None = None
        """The last /clock published, or None."""

    def report(self, leg: str, t_ns: int) -> int | None:
        """Note that ``leg`` is at state time ``t_ns``; return a new /clock [ns] or None."""
        if leg not in self.times:
            return None
        self.times[leg] = t_ns
        if any(t is None for t in self.times.values()):
            return None
        oldest = min(self.times.values())
        if self.clock_ns is not None and oldest <= self.clock_ns:
            return None
        self.clock_ns = oldest
        return oldest

    def own(self, t_ns: int, repeat: bool = False) -> int | None:
        """
        Note the owner's state at ``t_ns``; return the /clock [ns] to publish, or None.

        ``repeat`` (a stall republish) returns the last /clock again, so a stalled peer
        sees it once more, and moves nothing a fresh state would not.
        """
        moved = self.report('', t_ns)
        return self.clock_ns if repeat else moved


class RecorderPacing:
    """Lock-step: hold commands while the recorder lags more than ``lead_ns`` behind."""

    def __init__(self, lead_ns: int) -> None:
        """Pace on a recorder allowed ``lead_ns`` of sim time behind; 0 = do not pace."""
        self.lead_ns = lead_ns
        self.recorded_ns: int | None = None
        """The recorder's progress [ns] (its slowest per-step topic), None before the first."""
        self.waits = 0
        """Times a command was held for the recorder."""
        self._held: deque[float] = deque()
        self._progress_at = -math.inf
        self._reported_at = -math.inf

    @property
    def held(self) -> int:
        """Return the number of commands waiting for the recorder."""
        return len(self._held)

    def behind(self, time_ns: int) -> bool:
        """
        Return True when the recorder is more than ``lead_ns`` behind the state at ``time_ns``.

        Before its first progress the recorder is behind: the loop does not step before it
        has heard the run's start.
        """
        if self.lead_ns <= 0:
            return False
        return self.recorded_ns is None or time_ns - self.recorded_ns > self.lead_ns

    def hold(self, current: float, time_ns: int, wall: float) -> bool:
        """Return True if ``current`` must wait (it is then kept); False to step it now."""
        if not self._held and not self.behind(time_ns):
            return False
        if not self._held:
            self.waits += 1
            self._reported_at = wall
        self._held.append(current)
        return True

    def progress(self, recorded_ns: int, wall: float) -> None:
        """Take the recorder's latest recorder_progress [ns]."""
        self.recorded_ns = recorded_ns
        self._progress_at = wall

    def release(self, time_ns: int) -> float | None:
        """Return the next held command if the recorder has caught up with ``time_ns``."""
        if self._held and not self.behind(time_ns):
            return self._held.popleft()
        return None

    def report_due(self, wall: float, every: float) -> bool:
        """Return True (once per ``every`` s) while held with no progress for ``every`` s."""
        if not self._held or wall - max(self._progress_at, self._reported_at) < every:
            return False
        self._reported_at = wall
        return True


class CommandHold:
    """Real time: hold the last command; 0 A once none came for ``timeout`` s."""

    def __init__(self, timeout: float) -> None:
        """Start timed out: no command yet, so 0 A."""
        self.timeout = timeout
        self.current = 0.0
        self.received_at = -math.inf
        self.timed_out = True

    def receive(self, current: float, wall: float) -> None:
        """Take a command received at ``wall``."""
        self.current = current
        self.received_at = wall

    def forget(self) -> None:
        """Drop the held command (a paused run): 0 A until the next one comes."""
        self.current, self.received_at, self.timed_out = 0.0, -math.inf, True

    def applied(self, wall: float) -> tuple[float, bool]:
        """Return the current to apply at ``wall`` and whether the timeout state changed."""
        timed_out = wall - self.received_at > self.timeout
        changed = timed_out != self.timed_out
        self.timed_out = timed_out
        return (0.0 if timed_out else self.current), changed


def periods_due(now_ns: int, state_ns: int, period_ns: int,
                limit: int = CATCH_UP_LIMIT) -> tuple[int, int]:
    """
    Return (periods to integrate, periods skipped) for a plant at ``state_ns`` at ``now_ns``.

    Whole periods only; more than ``limit`` behind (a pause of the process or the machine),
    the oldest are skipped rather than integrated in one burst.
    """
    due = (now_ns - state_ns) // period_ns
    if due <= 0:
        return 0, 0
    if due > limit:
        return limit, due - limit
    return due, 0


class StepBook:
    """
    The simulator's steps and phase: waiting for the start, running, finished.

    The state's time is ``origin_ns + steps x period_ns``; the run is finished once
    ``duration`` [s] of scenario time has passed (0: never).
    """

    def __init__(self, period: float, origin_ns: int, duration: float) -> None:
        """Book a run of control ``period`` [s] starting at ``origin_ns``."""
        self.period = period
        self.period_ns = round(period * 1e9)
        self.origin_ns = origin_ns
        self.duration = duration
        self.steps = 0
        self.started = False
        self.finished = False
        self.commands = 0
        """Commands received."""
        self.rejected = 0
        """Commands refused: non-finite, or received before the start / after the end."""

    @property
    def time_ns(self) -> int:
        """Return the time [ns] of the current state (origin + steps x period)."""
        return self.origin_ns + self.steps * self.period_ns

    @property
    def scenario_time(self) -> float:
        """Return the scenario time t of the current state [s]."""
        return self.steps * self.period

    @property
    def phase(self) -> str:
        """Return 'waiting' (for the start), 'running' or 'finished'."""
        return 'finished' if self.finished else 'running' if self.started else 'waiting'

    @property
    def stepping(self) -> bool:
        """Return True while a command may advance the plant (started, not finished)."""
        return self.started and not self.finished

    def end_reached(self) -> bool:
        """Return True once ``duration`` of scenario time has been stepped."""
        return self.duration > 0.0 and self.steps * self.period_ns >= round(self.duration * 1e9)

    def values(self) -> tuple[tuple[str, object], ...]:
        """Return the run's diagnostics key-values: t, time_ns, steps, duration, counts."""
        return (('t', f'{self.scenario_time:.9f}'), ('time_ns', self.time_ns),
                ('steps', self.steps), ('duration', f'{self.duration:g}'),
                ('commands', self.commands), ('rejected', self.rejected))

    def take_command(self, current: float) -> tuple[float, bool]:
        """Count a command; return (current to apply, finite): a non-finite one is 0 A."""
        self.commands += 1
        if math.isfinite(current):
            return current, True
        self.rejected += 1
        return 0.0, False

    def start_line(self, mode: str) -> str:
        """Return the line logged at the start."""
        return (f'started {mode} at t0 = {self.origin_ns / 1e9:.9f} s'
                + (f', duration {self.duration:g} s' if self.duration > 0.0 else ''))

    def finish_line(self) -> str:
        """Return the line logged when ``duration`` is reached."""
        return (f'duration {self.duration:g} s reached at t = {self.time_ns / 1e9:.9f} s '
                f'after {self.steps} steps; no further stepping')

    def advance(self) -> int:
        """Count one more step; return the step number."""
        self.steps += 1
        return self.steps

    def catch_up(self, now_ns: int) -> tuple[int, int]:
        """
        Real time: return (periods to step, periods skipped) to reach the wall clock.

        The skipped periods move the origin on, so the state's time stays on the grid.
        """
        due, skipped = periods_due(now_ns, self.time_ns, self.period_ns)
        self.origin_ns += skipped * self.period_ns
        return due, skipped


class StallRepublish:
    """Lock-step: after ``timeout`` [s] of wall time without a command, the state again."""

    def __init__(self, timeout: float) -> None:
        """Start with no command heard."""
        self.timeout = timeout
        self.last = -math.inf
        self.stalls = 0
        """Times the state was republished after a stall."""

    def heard(self, wall: float) -> None:
        """Note a command (or a republish for another reason) at ``wall`` [s]."""
        self.last = wall

    def due(self, wall: float) -> bool:
        """Return True (and count a stall) when the state must go out again at ``wall``."""
        if wall - self.last < self.timeout:
            return False
        self.stalls += 1
        self.last = wall
        return True

    def check(self, wall: float, pacing: RecorderPacing, t: float, finished: bool,
              ) -> tuple[bool, Note | None]:
        """
        Return (send the last state again now, a line to log or None) at ``wall`` [s].

        While a command is held for the recorder the state goes out again at every check:
        for a recorder that connects late, and so that the controller's stall watchdog sees
        the simulator alive while it waits. Otherwise it goes out after ``timeout`` without
        a command; the first stall of a run (at scenario time ``t``) is logged.
        """
        if pacing.held:
            note = None
            if pacing.report_due(wall, RECORDER_WAIT_TIMEOUT):
                note = (1, f'no recorder_progress for {RECORDER_WAIT_TIMEOUT:g} s at t = '
                           f'{t:.3f} s: lock-step waits for the recorder')
            self.heard(wall)
            return True, note
        if not self.due(wall):
            return False, None
        if self.stalls == 1 and not finished:
            return True, (0, f'no command for {self.timeout:g} s at t = {t:.3f} s; '
                             'republishing joint_states and /clock')
        return True, None


def skip_note(due: int, skipped: int) -> Note | None:
    """Real time: the warning when :meth:`StepBook.catch_up` skipped periods, else None."""
    return ((1, f'{due + skipped} control periods behind the wall clock; skipping {skipped}')
            if skipped else None)


def hold_note(hold: CommandHold, changed: bool) -> Note | None:
    """Return the line to log when the real-time command hold changed state, else None."""
    if not changed:
        return None
    if hold.timed_out:
        return 1, f'no current_command for {hold.timeout:g} s: applying 0 A'
    return 0, 'current_command received: applying it'


def status(book: StepBook, mode: str, hold: CommandHold, conflict: str | None = None,
           ) -> tuple[int, str]:
    """
    Return (level, message) of the simulator's /diagnostics: 0 OK, 1 WARN, 2 ERROR.

    WARN while a real-time run applies 0 A for want of a command; ERROR while ``conflict``
    (more than one publisher on the command topic, :class:`CommandSource`) applies none.
    """
    warn = mode == 'realtime' and book.started and hold.timed_out
    message = {'waiting': 'waiting for ~/start', 'running': f'{mode} running',
               'finished': 'duration reached'}[book.phase]
    if warn:
        message += f'; no command for {hold.timeout:g} s, applying 0 A'
    if conflict is not None:
        return 2, f'{message}; {conflict}: no command is applied'
    return int(warn), message


class CommandSource(CommandPublishers):
    """
    The simulator's side of :class:`CommandPublishers`: one controller, or no command.

    While more than one publisher is on ``current_command`` no command is applied: in
    lock-step a command steps nothing (the plant stays where it is, sim time stops), in
    real time the amplifier applies 0 A, as when no command comes.
    """

    def __init__(self, topic: str = 'current_command') -> None:
        """Start with no command refused."""
        super().__init__(topic)
        self.refused = 0
        """Commands refused because more than one publisher was on the topic."""

    def admit(self, current: float) -> float | None:
        """Return ``current`` to apply, or None to refuse it (more than one publisher)."""
        if self.conflict:
            self.refused += 1
            return None
        return current
