# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
A periodic callback on a node's clock that works on the EventsExecutor with sim time.

On the wall clock it is an ordinary rclpy timer. On sim time it is a clock jump callback:
rclpy's TimeSource calls it from the /clock subscription right after the clock moved, and
it fires when a period boundary has been reached. This is what an rcl timer on ROS time
does, minus the second executor pass, and it works where the EventsExecutor's timers
manager does not support a simulation clock (ros2/rclcpp#2457; seen here as timers firing
twice for one /clock value, or not for a second). A /clock value published again (delta
0) fires nothing; a jump backwards (the simulator restarted) restarts the period grid and
fires at once.

The callback runs inside rcl's jump-callback loop, so it must not create or destroy
anything on the node's ROS clock (timers or jump callbacks); :meth:`ClockTicker.set_period`
only changes a number.
"""

from __future__ import annotations

from typing import Callable

from rclpy.clock import JumpThreshold
from rclpy.clock import TimeJump
from rclpy.duration import Duration
from rclpy.node import Node


class ClockTicker:
    """Call ``callback()`` every ``period`` seconds of ``node``'s clock."""

    def __init__(self, node: Node, period: float, callback: Callable[[], None]) -> None:
        """Start ticking, on /clock while ``use_sim_time`` is set, else on an rclpy timer."""
        self._node = node
        self._callback = callback
        self._period = period
        self._period_ns = round(period * 1e9)
        self._next_ns: int | None = None
        self._timer = None
        self._jump = None
        sim_time = bool(node.get_parameter('use_sim_time').value)
        self.sim_time = not sim_time
        self.set_sim_time(sim_time)
        node.add_post_set_parameters_callback(self._on_parameters)

    @property
    def period(self) -> float:
        """Return the period [s]."""
        return self._period

    def set_period(self, period: float) -> None:
        """Use ``period`` [s] from the next tick on."""
        if period == self._period:
            return
        self._period, self._period_ns = period, round(period * 1e9)
        self._next_ns = None
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = self._node.create_timer(period, self._callback)

    def set_sim_time(self, sim_time: bool) -> None:
        """Tick on /clock jumps (``True``) or on an rclpy timer (``False``)."""
        if sim_time == self.sim_time:
            return
        self.cancel()
        self.sim_time = sim_time
        if sim_time:
            threshold = JumpThreshold(min_forward=Duration(nanoseconds=1),
                                      min_backward=Duration(nanoseconds=-1),
                                      on_clock_change=False)
            self._jump = self._node.get_clock().create_jump_callback(
                threshold, post_callback=self._on_jump)
        else:
            self._timer = self._node.create_timer(self._period, self._callback)

    def cancel(self) -> None:
        """Stop ticking."""
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None
        if self._jump is not None:
            self._jump.unregister()
            self._jump = None
        self._next_ns = None

    def _on_parameters(self, parameters: list) -> None:
        for parameter in parameters:
            if parameter.name == 'use_sim_time':
                self.set_sim_time(bool(parameter.value))

    def _on_jump(self, jump: TimeJump) -> None:
        now_ns = self._node.get_clock().now().nanoseconds
        if now_ns <= 0:
            return  # sim time active, no /clock yet
        if jump.delta.nanoseconds < 0:
            self._next_ns = None
        if self._next_ns is not None and now_ns < self._next_ns:
            return
        if self._next_ns is None or now_ns - self._next_ns >= self._period_ns:
            self._next_ns = now_ns + self._period_ns
        else:
            self._next_ns += self._period_ns
        self._callback()
