# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""ClockTicker: one tick per period of sim time, driven by clock jumps, no executor needed."""

from __future__ import annotations

import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.time import Time

from orthosis_ntsm.ros_ticker import ClockTicker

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

    def set(self, ns: int) -> None:
        self.node.get_clock().set_ros_time_override(Time(nanoseconds=ns))


def test_if_sim_time_advances_one_period_per_update_then_expect_one_tick_each(rclpy_context):
    sim = SimClock(rclpy_context)
    for step in range(5):
        sim.set(1000 * MS + step * MS)
    assert sim.ticks == [1000 * MS + step * MS for step in range(5)]
    assert sim.ticker.sim_time


def test_if_a_clock_value_repeats_then_expect_no_second_tick(rclpy_context):
    sim = SimClock(rclpy_context)
    sim.set(1000 * MS)
    sim.set(1000 * MS)
    sim.set(1001 * MS)
    sim.set(1001 * MS)
    assert sim.ticks == [1000 * MS, 1001 * MS]


def test_if_the_clock_moves_less_than_a_period_then_expect_the_tick_at_the_boundary(rclpy_context):
    sim = SimClock(rclpy_context)
    for ns in (1000 * MS, 1000 * MS + MS // 2, 1001 * MS, 1001 * MS + 1, 1002 * MS):
        sim.set(ns)
    assert sim.ticks == [1000 * MS, 1001 * MS, 1002 * MS]


def test_if_the_clock_jumps_ahead_then_expect_one_tick_and_a_new_grid(rclpy_context):
    sim = SimClock(rclpy_context)
    sim.set(1000 * MS)
    sim.set(1010 * MS + 300_000)      # ten periods at once: one tick, like an rcl timer
    sim.set(1011 * MS)                # less than a period after the jump: nothing yet
    sim.set(1011 * MS + 300_000)
    assert sim.ticks == [1000 * MS, 1010 * MS + 300_000, 1011 * MS + 300_000]


def test_if_the_clock_goes_back_then_expect_a_tick_at_once(rclpy_context):
    sim = SimClock(rclpy_context)
    sim.set(1000 * MS)
    sim.set(1001 * MS)
    sim.set(1000 * MS)                # the simulator restarted
    assert sim.ticks == [1000 * MS, 1001 * MS, 1000 * MS]


def test_if_the_period_changes_then_expect_the_new_period_from_the_next_tick(rclpy_context):
    sim = SimClock(rclpy_context)
    sim.set(1000 * MS)
    sim.ticker.set_period(2e-3)
    for step in range(1, 6):
        sim.set(1000 * MS + step * MS)
    assert sim.ticks == [1000 * MS, 1001 * MS, 1003 * MS, 1005 * MS]
    assert sim.ticker.period == 2e-3


def test_if_use_sim_time_is_cleared_then_expect_an_rclpy_timer_and_no_jump_ticks(rclpy_context):
    sim = SimClock(rclpy_context)
    sim.node.set_parameters([Parameter('use_sim_time', value=False)])
    assert not sim.ticker.sim_time
    assert len(list(sim.node.timers)) == 1
    sim.set(1000 * MS)
    assert sim.ticks == []
    sim.ticker.cancel()
    assert not list(sim.node.timers)
