# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
A periodic callback on a node's clock that works on the EventsExecutor with sim time.

On the wall clock it is an rclpy timer placed on a grid (below). On sim time it is a clock
jump callback: rclpy's TimeSource calls it from the /clock subscription right after the
clock moved, and it fires when a period boundary has been reached. This is what an rcl
timer on ROS time does, minus the second executor pass, and it works where the
EventsExecutor's timers manager does not support a simulation clock (ros2/rclcpp#2457;
seen here as timers firing twice for one /clock value, or not for a second). A /clock
value published again (delta 0) fires nothing; a jump backwards (the simulator restarted)
restarts the period grid and fires at once.

The callback runs inside rcl's jump-callback loop, so it must not create or destroy
anything on the node's ROS clock (timers or jump callbacks); on sim time
:meth:`ClockTicker.set_timing` only changes a number.

On the wall clock the ticks fall on a fixed grid, whole multiples of the period plus
``offset``, so nodes on one machine tick at known phases to each other (as cyclic
fieldbus devices do on a distributed clock). With ``spin`` > 0 the tick wakes that much
early, sleeps until FINAL_SPIN_NS before its grid time, takes the node's inputs (``poll``),
so the tick finds them handled, and busy-waits the rest. The EventsExecutor's timer chain
(a timer thread, then two events on the main thread) wakes about 150 us late at p50; a
sleep of a SCHED_FIFO thread has no timer slack and ends within tens of microseconds, so
the tick lands near its time for about FINAL_SPIN_NS x rate of a core, not ``spin`` x rate
(doc/realtime.md has the figures).

Under :func:`orthosis_ntsm.ros.node_main.spin` ticks of a period up to DRIVE_PERIOD_MAX_NS
are driven instead (:class:`TickDriver`): the spin loop sleeps until the next grid time
itself and runs the tick, and lets the executor serve the node's other callbacks (services,
timers, messages not taken by a tick) once every SERVE_PERIOD_NS, in the gap before a tick.
An rclpy timer at 1 kHz costs the EventsExecutor a timer thread and two events per period
(about 7 % of a core), and fires about 150 us late; a SCHED_FIFO thread's own sleep lands as
the bare loop's does. A driven tick with ``spin`` wakes that much early, takes the inputs
(``poll``) and sleeps again until its time, with no busy-wait: its time does not move with
how much input there was to handle.
"""

from __future__ import annotations

import time
from typing import Callable

from orthosis_ntsm.core.params import check_tick_timing
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import JumpThreshold
from rclpy.clock import TimeJump
from rclpy.duration import Duration
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.task import Future
from rclpy.time import Time


def grid_at_or_before(t_ns: int, period_ns: int, offset_ns: int = 0) -> int:
    """Return the latest grid time k x period + offset [ns] at or before ``t_ns``."""
    return t_ns - (t_ns - offset_ns) % period_ns


def grid_after(t_ns: int, period_ns: int, offset_ns: int = 0) -> int:
    """Return the earliest grid time k x period + offset [ns] after ``t_ns``."""
    return grid_at_or_before(t_ns, period_ns, offset_ns) + period_ns


FINAL_SPIN_NS = 50_000
"""A tick that wakes early sleeps until this long before its grid time, then busy-waits [ns]."""

SERVE_PERIOD_NS = 5_000_000
"""Driven ticks: the executor serves the node's other callbacks at least this often [ns]."""

SERVE_MARGIN_NS = 400_000
"""Driven ticks: the executor's turn ends this long before the next tick's wake-up [ns]."""

DRIVE_PERIOD_MAX_NS = 2_000_000
"""Only ticks this frequent are driven [ns]: a slower timer costs less than the executor's
turns between its ticks (the 100 Hz trajectory publisher: 2.9 % of a core on its timer,
3.4 % driven)."""


class TickDriver:
    """
    The wall-clock ticks of one node's ClockTickers, run by its spin loop (module docstring).

    Until :meth:`start` (and after :meth:`stop`) every ticker runs on an rclpy timer, so a
    node spun by any other executor loop (the tests) ticks as before.
    """

    def __init__(self) -> None:
        """Drive nothing yet."""
        self.tickers: list[ClockTicker] = []
        self.driving = False
        self._wake: Future | None = None
        self._serve_ns = 0

    @staticmethod
    def of(node: Node) -> TickDriver:
        """Return ``node``'s driver (made at its first use)."""
        driver = getattr(node, '_orthosis_tick_driver', None)
        if driver is None:
            driver = TickDriver()
            node._orthosis_tick_driver = driver
        return driver

    def wake_future(self) -> Future:
        """Return a future completed when the driven tickers change (the spin returns)."""
        if self._wake is None or self._wake.done():
            self._wake = Future()
        return self._wake

    def changed(self) -> None:
        """Note that a ticker was added, removed or retimed."""
        if self._wake is not None and not self._wake.done():
            self._wake.set_result(None)

    def start(self) -> None:
        """Drive the wall-clock ticks from the spin loop (:meth:`turn`)."""
        self.driving = True
        for ticker in list(self.tickers):
            ticker._drive()

    def stop(self) -> None:
        """Hand the ticks back to rclpy timers (none if the context has ended)."""
        self.driving = False
        for ticker in list(self.tickers):
            try:
                ticker._undrive()
            except (RCLError, InvalidHandle, RuntimeError):
                ticker.driven = False

    def turn(self, executor, timeout: float) -> None:
        """
        One turn of the spin loop: serve the executor, or sleep to the next tick and run it.

        Without a driven ticker the executor spins for ``timeout`` [s] (or until one comes).
        """
        driven = [ticker for ticker in self.tickers if ticker.driven]
        if not driven:
            executor.spin_until_future_complete(self.wake_future(), timeout_sec=timeout)
            return
        ticker = min(driven, key=ClockTicker.wake_ns)
        wake = ticker.wake_ns()
        now = time.time_ns()
        if now >= self._serve_ns:
            window = wake - now - SERVE_MARGIN_NS
            late = now - self._serve_ns > SERVE_PERIOD_NS   # ticks too dense for a gap
            if window > 0 or late:
                self._serve_ns = now + SERVE_PERIOD_NS
                executor.spin_until_future_complete(
                    self.wake_future(), timeout_sec=min(max(window, 0) / 1e9, timeout))
                return
        rest = wake - time.time_ns()
        if rest > ticker._period_ns:   # the wall clock was set back: a new grid from now
            ticker.due_ns = None
            return
        if rest > 0:
            time.sleep(rest / 1e9)
        ticker._on_driven()


class ClockTicker:
    """Call ``callback()`` every ``period`` seconds of ``node``'s clock."""

    def __init__(self, node: Node, period: float, callback: Callable[[], None],
                 offset: float = 0.0, spin: float = 0.0,
                 poll: Callable[[], None] | None = None) -> None:
        """
        Start ticking, on /clock while ``use_sim_time`` is set, else on an rclpy timer.

        ``offset`` and ``spin`` [s] place the wall-clock ticks (module docstring); ``poll``
        takes the node's inputs while a tick busy-waits, so the tick finds them handled.
        """
        check_tick_timing(period, offset, spin)
        self._node = node
        self._callback = callback
        self._poll = poll
        self._period = period
        self._period_ns = round(period * 1e9)
        self._offset_ns, self._spin_ns = round(offset * 1e9), round(spin * 1e9)
        self._next_ns: int | None = None
        self._timer = None
        self._jump = None
        self._driver = TickDriver.of(node)
        self.driven = False
        """True while the node's spin loop runs the wall-clock ticks (TickDriver)."""
        self.due_ns: int | None = None
        """On the wall clock, the grid time [ns] of the tick being run (or the last one)."""
        self.early_wakeups = 0
        """Wall-clock wake-ups dropped because they came too early for the next grid time."""
        sim_time = bool(node.get_parameter('use_sim_time').value)
        self.sim_time = not sim_time
        self.set_sim_time(sim_time)
        node.add_post_set_parameters_callback(self._on_parameters)

    @property
    def period(self) -> float:
        """Return the period [s]."""
        return self._period

    def grid_at_or_before(self, t_ns: int) -> int:
        """Return the latest wall-clock tick time [ns] at or before ``t_ns``."""
        return grid_at_or_before(t_ns, self._period_ns, self._offset_ns)

    def set_period(self, period: float) -> None:
        """Use ``period`` [s] from the next tick on."""
        self.set_timing(period, self._offset_ns / 1e9, self._spin_ns / 1e9)

    def set_timing(self, period: float, offset: float, spin: float) -> None:
        """Use ``period``, ``offset`` and ``spin`` [s] from the next tick on."""
        check_tick_timing(period, offset, spin)
        timing = (round(period * 1e9), round(offset * 1e9), round(spin * 1e9))
        if timing == (self._period_ns, self._offset_ns, self._spin_ns):
            return
        self._period = period
        self._period_ns, self._offset_ns, self._spin_ns = timing
        self._next_ns = None
        if self._timer is not None or self.driven:
            self._destroy_timer()
            self._start_wall()

    # -- wall clock ----------------------------------------------------------------------

    def _destroy_timer(self) -> None:
        """Stop the wall-clock ticks; their grid starts afresh with the next timer."""
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None
        if self in self._driver.tickers:
            self._driver.tickers.remove(self)
            self.driven = False
            self._driver.changed()
        self.due_ns = None

    def _start_wall(self) -> None:
        """Start the wall-clock ticks: driven by the spin loop if it drives, else a timer."""
        self._driver.tickers.append(self)
        if self._driver.driving and self._period_ns <= DRIVE_PERIOD_MAX_NS:
            self.driven = True
            self._driver.changed()
        else:
            self._timer = self._wall_timer()

    def _drive(self) -> None:
        """Let the spin loop drive the ticks from now on: the rclpy timer goes (grid kept)."""
        if self._timer is not None and self._period_ns <= DRIVE_PERIOD_MAX_NS:
            self._node.destroy_timer(self._timer)
            self._timer = None
            self.driven = True

    def _undrive(self) -> None:
        """Back to an rclpy timer (the spin loop ended)."""
        if self.driven:
            self.driven = False
            self._timer = self._wall_timer()

    def wake_ns(self) -> int:
        """Return when a driven tick wakes next [ns]: ``spin`` before its grid time."""
        due = self.due_ns
        if due is None:
            due = grid_after(time.time_ns() + self._spin_ns, self._period_ns, self._offset_ns)
            self.due_ns = due - self._period_ns   # the grid this tick starts from
        return due + self._period_ns - self._spin_ns

    def _on_driven(self) -> None:
        # The next grid time after the last one run, or, after a pause of more than a
        # period, the latest one now due: one tick, never two for one grid time.
        now = time.time_ns()
        due = max(self.due_ns + self._period_ns,
                  grid_at_or_before(now + self._spin_ns, self._period_ns, self._offset_ns))
        self.due_ns = due
        if self._spin_ns and self._poll is not None:
            self._poll()   # woken ``spin`` early: the inputs now, so the tick finds them taken
        rest = due - time.time_ns()
        if rest > 0:
            time.sleep(min(rest, self._period_ns) / 1e9)
        while time.time_ns() < due and due - time.time_ns() < self._period_ns:
            pass   # the sleep ends on the monotonic clock (a clock set back: no wait)
        self._callback()

    def _wall_timer(self):
        """
        Create the rclpy timer so that it fires ``spin`` before each grid time.

        An rcl timer's periods count from its creation, so this waits (busy, at most one
        period) for the wake time before the next grid time and creates it then. The
        node's clock off sim time is the system clock, which ``time.time_ns`` reads.
        """
        wake = grid_after(time.time_ns() + self._spin_ns, self._period_ns,
                          self._offset_ns) - self._spin_ns
        while time.time_ns() < wake:
            pass
        return self._node.create_timer(self._period, self._on_wall_timer)

    def _on_wall_timer(self) -> None:
        # The grid time this wake-up is for: the first after (now + spin - period), so a
        # late wake-up runs at once; never one already run. A wake-up more than 2 x spin
        # before its grid time is dropped, the timer's next call comes in time for it
        # (the EventsExecutor now and then calls the timer twice in one period).
        now = time.time_ns()
        due = grid_after(now + self._spin_ns - self._period_ns, self._period_ns,
                         self._offset_ns)
        if self.due_ns is not None and due <= self.due_ns:
            due = self.due_ns + self._period_ns
            if due - now > 2 * self._spin_ns:
                self.early_wakeups += 1
                return
        self.due_ns = due
        if self._spin_ns:
            self._spin_until(due)
        self._callback()

    def _spin_until(self, t_ns: int) -> None:
        """Sleep until FINAL_SPIN_NS before ``t_ns``, take inputs with ``poll``, busy-wait."""
        rest = t_ns - FINAL_SPIN_NS - time.time_ns()
        if rest > 0:
            time.sleep(rest / 1e9)
        if self._poll is not None:
            self._poll()
        while time.time_ns() < t_ns:
            pass

    def set_sim_time(self, sim_time: bool) -> None:
        """Tick on /clock jumps (``True``) or on an rclpy timer (``False``)."""
        if sim_time == self.sim_time:
            return
        self.cancel()
        self.sim_time = sim_time
        if sim_time:
            self._start_sim()
        else:
            self._start_wall()

    def _start_sim(self) -> None:
        """Start the sim-time ticks: a jump callback on the node's ROS clock."""
        threshold = JumpThreshold(min_forward=Duration(nanoseconds=1),
                                  min_backward=Duration(nanoseconds=-1), on_clock_change=False)
        self._jump = self._node.get_clock().create_jump_callback(
            threshold, post_callback=self._on_jump)

    def cancel(self) -> None:
        """Stop ticking."""
        self._destroy_timer()
        if self._jump is not None:
            self._jump.unregister()
            self._jump = None
        self._next_ns = None

    def _on_parameters(self, parameters: list) -> None:
        for parameter in parameters:
            if parameter.name == 'use_sim_time':
                self.set_sim_time(bool(parameter.value))

    def _on_jump(self, jump: TimeJump) -> None:
        if self._reached(self._node.get_clock().now().nanoseconds, jump.delta.nanoseconds < 0):
            self._callback()

    def _reached(self, now_ns: int, backwards: bool) -> bool:
        """Sim time: return True when the clock's move to ``now_ns`` reaches a tick."""
        if now_ns <= 0:
            return False  # sim time active, no /clock yet
        if backwards:
            self._next_ns = None
        if self._next_ns is not None and now_ns < self._next_ns:
            return False
        if self._next_ns is None or now_ns - self._next_ns >= self._period_ns:
            self._next_ns = now_ns + self._period_ns
        else:
            self._next_ns += self._period_ns
        return True


class StampTicker(ClockTicker):
    """
    A :class:`ClockTicker` whose sim time is the stamps the node passes to :meth:`saw`.

    For the lock-step controller (``tick_source:=joint_states``): the simulator stamps each
    joint state with its state time, so the state's stamp is the sim time, and the tick at
    t runs as the state stamped t arrives, with the rule a /clock tick has (a stamp seen
    again fires nothing; one that goes back restarts the grid and fires at once). The node
    then takes no /clock (the delivery saved is one per control period); its ROS clock
    follows the stamps. On the wall clock it is a ClockTicker.
    """

    def __init__(self, *args, **kwargs) -> None:
        """Start as a ClockTicker does (its arguments), with no stamp seen."""
        self._stamp_ns: int | None = None
        super().__init__(*args, **kwargs)

    def _start_sim(self) -> None:
        """Start the sim-time ticks: on the stamps :meth:`saw` is given, with no /clock."""
        self._node._time_source.detach_node()   # rclpy's /clock subscription goes

    def saw(self, stamp_ns: int) -> None:
        """Sim time: the node's clock moves to ``stamp_ns``; tick if that reaches a tick."""
        if not self.sim_time or stamp_ns == self._stamp_ns:
            return
        backwards = self._stamp_ns is not None and stamp_ns < self._stamp_ns
        self._stamp_ns = stamp_ns
        self._node.get_clock().set_ros_time_override(Time(nanoseconds=stamp_ns))
        if self._reached(stamp_ns, backwards):
            self._callback()
