# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
ClockTicker on sim time and on the wall clock.

On sim time: one tick per period, driven by clock jumps, no executor needed. On the wall
clock: ticks on the grid of whole periods plus an offset.
"""

from __future__ import annotations

import time

import numpy as np
from orthosis_ntsm.core.params import check_tick_timing
from orthosis_ntsm.errors import ParameterError
from orthosis_ntsm.ros.ticker import ClockTicker
from orthosis_ntsm.ros.ticker import grid_after
from orthosis_ntsm.ros.ticker import grid_at_or_before
import pytest
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.time import Time

pytestmark = pytest.mark.ros

MS = 1_000_000


class SimClock:
    """A node on sim time whose clock the test sets, as the TimeSource would from /clock."""

    def __init__(self, context: rclpy.Context, period: float = 1e-3) -> None:
        self.node = rclpy.create_node(
            'ticker_test', context=context,
            parameter_overrides=[Parameter('use_sim_time', value=True)])
        self.ticks: list[int] = []
        self.ticker = ClockTicker(self.node, period, self._on_tick)

    def _on_tick(self) -> None:
        self.ticks.append(self.node.get_clock().now().nanoseconds)

    def set_time(self, ns: int) -> None:
        self.node.get_clock().set_ros_time_override(Time(nanoseconds=ns))


def test_if_sim_time_advances_one_period_per_update_then_expect_one_tick_each(rclpy_context):
    sim = SimClock(rclpy_context)
    for step in range(5):
        sim.set_time(1000 * MS + step * MS)
    assert sim.ticks == [1000 * MS + step * MS for step in range(5)]
    assert sim.ticker.sim_time


def test_if_a_clock_value_repeats_then_expect_no_second_tick(rclpy_context):
    sim = SimClock(rclpy_context)
    sim.set_time(1000 * MS)
    sim.set_time(1000 * MS)
    sim.set_time(1001 * MS)
    sim.set_time(1001 * MS)
    assert sim.ticks == [1000 * MS, 1001 * MS]


def test_if_the_clock_moves_less_than_a_period_then_expect_the_tick_at_the_boundary(rclpy_context):
    sim = SimClock(rclpy_context)
    for ns in (1000 * MS, 1000 * MS + MS // 2, 1001 * MS, 1001 * MS + 1, 1002 * MS):
        sim.set_time(ns)
    assert sim.ticks == [1000 * MS, 1001 * MS, 1002 * MS]


def test_if_the_clock_jumps_ahead_then_expect_one_tick_and_a_new_grid(rclpy_context):
    sim = SimClock(rclpy_context)
    sim.set_time(1000 * MS)
    sim.set_time(1010 * MS + 300_000)      # ten periods at once: one tick, like an rcl timer
    sim.set_time(1011 * MS)                # less than a period after the jump: nothing yet
    sim.set_time(1011 * MS + 300_000)
    assert sim.ticks == [1000 * MS, 1010 * MS + 300_000, 1011 * MS + 300_000]


def test_if_the_clock_goes_back_then_expect_a_tick_at_once(rclpy_context):
    sim = SimClock(rclpy_context)
    sim.set_time(1000 * MS)
    sim.set_time(1001 * MS)
    sim.set_time(1000 * MS)                # the simulator restarted
    assert sim.ticks == [1000 * MS, 1001 * MS, 1000 * MS]


def test_if_the_period_changes_then_expect_the_new_period_from_the_next_tick(rclpy_context):
    sim = SimClock(rclpy_context)
    sim.set_time(1000 * MS)
    sim.ticker.set_period(2e-3)
    for step in range(1, 6):
        sim.set_time(1000 * MS + step * MS)
    assert sim.ticks == [1000 * MS, 1001 * MS, 1003 * MS, 1005 * MS]
    assert sim.ticker.period == 2e-3


def test_if_use_sim_time_is_cleared_then_expect_an_rclpy_timer_and_no_jump_ticks(rclpy_context):
    sim = SimClock(rclpy_context)
    sim.node.set_parameters([Parameter('use_sim_time', value=False)])
    assert not sim.ticker.sim_time
    assert len(list(sim.node.timers)) == 1
    sim.set_time(1000 * MS)
    assert sim.ticks == []
    sim.ticker.cancel()
    assert not list(sim.node.timers)


def test_grid_times_are_whole_periods_plus_the_offset():
    assert grid_at_or_before(1000 * MS + 700_000, MS, 600_000) == 1000 * MS + 600_000
    assert grid_at_or_before(1000 * MS + 600_000, MS, 600_000) == 1000 * MS + 600_000
    assert grid_at_or_before(1000 * MS + 500_000, MS, 600_000) == 999 * MS + 600_000
    assert grid_after(1000 * MS + 600_000, MS, 600_000) == 1001 * MS + 600_000
    assert grid_after(1000 * MS, MS) == 1001 * MS


def test_tick_timing_outside_the_period_is_refused_naming_the_parameter():
    check_tick_timing(1e-3, 0.0, 0.0)
    check_tick_timing(1e-3, 9.99e-4, 3e-4)
    for offset, spin, name in ((1e-3, 0.0, 'tick_offset'), (-1e-6, 0.0, 'tick_offset'),
                               (0.0, 1e-3, 'tick_spin'), (0.0, -1e-6, 'tick_spin')):
        with pytest.raises(ParameterError, match=name):
            check_tick_timing(1e-3, offset, spin)


class WallTicks:
    """A node on the wall clock that records each tick's time and grid time [ns]."""

    def __init__(self, context: rclpy.Context, offset: float, spin: float) -> None:
        self.node = rclpy.create_node('wall_ticker_test', context=context)
        self.ticks: list[tuple[int, int]] = []
        self.polls = 0
        self.ticker = ClockTicker(self.node, 1e-3, self._on_tick, offset, spin,
                                  poll=self._on_poll)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)

    def _on_tick(self) -> None:
        self.ticks.append((time.time_ns(), self.ticker.due_ns))

    def _on_poll(self) -> None:
        self.polls += 1

    def run(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Spin until ``count`` more ticks; return their times and grid times [ns]."""
        start = len(self.ticks)
        deadline = time.monotonic() + 10.0
        while len(self.ticks) < start + count:
            assert time.monotonic() < deadline, 'timed out waiting for wall-clock ticks'
            self.executor.spin_once(timeout_sec=0.05)
        ticks = np.array(self.ticks[start:start + count], dtype=np.int64)
        return ticks[:, 0], ticks[:, 1]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def assert_on_the_grid(due: np.ndarray, offset_ns: int) -> None:
    """Grid times are whole milliseconds plus the offset, each one once, in order."""
    # Each once: a tick twice in one period would be two commands and a law step of dt ~ 0.
    assert np.all(due % MS == offset_ns), sorted(set((due % MS).tolist()))
    assert np.all(np.diff(due) >= MS)


def test_wall_ticks_fall_on_the_grid_and_never_before_their_time(rclpy_context):
    # A plain rclpy timer (spin 0), created on the grid. How late a tick comes depends on
    # the machine (bench_realtime.py measures it); that it belongs to one grid time, in
    # order, and never runs before it does not.
    wall = WallTicks(rclpy_context, offset=4e-4, spin=0.0)
    try:
        ticks, due = wall.run(100)
        assert_on_the_grid(due, 400_000)
        assert np.all(ticks >= due)
        assert wall.polls == 0
    finally:
        wall.close()


def test_wall_ticks_with_spin_wait_for_their_time_and_poll_meanwhile(rclpy_context):
    # With spin the timer fires early and the tick waits for its grid time (a sleep, then
    # a short busy-wait), taking inputs (poll) before it; a new offset moves the grid.
    wall = WallTicks(rclpy_context, offset=4e-4, spin=4e-4)
    try:
        ticks, due = wall.run(100)
        assert_on_the_grid(due, 400_000)
        assert np.all(ticks >= due)
        assert wall.polls > 0
        wall.ticker.set_timing(1e-3, 1e-4, 4e-4)
        wall.run(2)
        ticks, due = wall.run(100)
        assert_on_the_grid(due, 100_000)
        assert np.all(ticks >= due)
    finally:
        wall.close()


def test_a_second_wake_up_in_one_period_runs_no_second_tick(rclpy_context):
    # The timer's callback called twice in a row, as the EventsExecutor now and then does:
    # one tick, and the second wake-up is dropped (it is a period early for the next).
    wall = WallTicks(rclpy_context, offset=0.0, spin=0.0)
    try:
        wall.ticker._on_wall_timer()
        wall.ticker._on_wall_timer()
        assert len(wall.ticks) == 1 and wall.ticker.early_wakeups == 1
    finally:
        wall.close()


@pytest.mark.parametrize('spin', [0.0, 4e-4])
def test_under_the_node_spin_loop_the_ticks_are_driven_on_the_grid_and_callbacks_still_run(
        rclpy_context, spin):
    # node_main.spin runs the wall-clock ticks itself (TickDriver: its own sleep, no rclpy
    # timer) and lets the executor serve the node's other callbacks between ticks; with
    # spin a tick wakes early, takes its inputs (poll) and sleeps again until its time.
    from orthosis_ntsm.ros.node_main import spin as spin_node
    from orthosis_ntsm.ros.node_main import StopRequest
    wall = WallTicks(rclpy_context, offset=3e-4, spin=spin)
    wall.executor.remove_node(wall.node)
    wall.executor.shutdown()
    served: list[int] = []
    wall.node.create_timer(0.005, lambda: served.append(time.time_ns()))
    slow_ticks: list[bool] = []   # a 100 Hz ticker keeps its rclpy timer (cheaper at 100 Hz)
    slow = ClockTicker(wall.node, 0.01, lambda: slow_ticks.append(slow.driven))
    stop = StopRequest()
    driven: list[bool] = []

    def on_tick() -> None:
        wall._on_tick()
        driven.append(wall.ticker.driven and wall.ticker._timer is None)
        if len(wall.ticks) == 150:
            wall.ticker.set_timing(1e-3, 7e-4, spin)   # a new grid from the next tick
        if len(wall.ticks) == 300:
            stop.signal = 15
    wall.ticker._callback = on_tick
    try:
        spin_node(wall.node, lambda node: EventsExecutor(context=node.context), stop)
        ticks = np.array(wall.ticks, dtype=np.int64)
        assert wall.polls == (len(wall.ticks) if spin else 0)
        assert all(driven) and not wall.ticker.driven
        assert_on_the_grid(ticks[:150, 1], 300_000)
        assert_on_the_grid(ticks[152:, 1], 700_000)
        assert np.all(ticks[:, 0] >= ticks[:, 1])
        assert len(served) >= 20   # about 60 in 0.3 s
        assert len(slow_ticks) >= 10 and not any(slow_ticks)   # about 30
    finally:
        wall.node.destroy_node()


def test_a_stamp_ticker_on_the_wall_clock_is_driven_as_a_clock_ticker_is(rclpy_context):
    # tick_source:=joint_states off sim time: the spin loop drives its ticks, no rclpy timer.
    from orthosis_ntsm.ros.ticker import StampTicker
    from orthosis_ntsm.ros.ticker import TickDriver
    node = rclpy.create_node('stamp_ticker_test', context=rclpy_context)
    try:
        ticker = StampTicker(node, 1e-3, lambda: None)
        driver = TickDriver.of(node)
        assert ticker in driver.tickers
        driver.start()
        assert ticker.driven and ticker._timer is None
        driver.stop()
        assert not ticker.driven and ticker._timer is not None
    finally:
        node.destroy_node()
