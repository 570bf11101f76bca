# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The ``main()`` every node of the package shares, in the ros2/demos pattern.

Every node spins on rclpy's EventsExecutor: at 1 kHz it keeps the timer period p99 near
1014 us against 1149 us for the SingleThreadedExecutor, and it roughly halves the CPU
time per message, which is what bounds a lock-step run. Its ``spin()`` dispatches nothing
in rclpy 7.1.6, so this loops on ``spin_until_future_complete`` with a timeout (see
SPIN_TIMEOUT). Its timers manager
does not support a simulation clock (ros2/rclcpp#2457: timers fire twice for one /clock
value, or not for a second), so the periodic work of a node on sim time runs from a
clock jump callback instead (:class:`orthosis_ntsm.ros.ticker.ClockTicker`). On the wall
clock a node's ticks of up to 2 ms run from the spin loop itself, which lets the executor
serve the rest between them (:class:`orthosis_ntsm.ros.ticker.TickDriver`).
"""

from __future__ import annotations

import argparse
import gc
import os
import signal
import sys
import time
from typing import Callable, Sequence

from orthosis_ntsm.core.paramspec import ParamSpec
from orthosis_ntsm.errors import one_line
from orthosis_ntsm.errors import OrthosisError
from orthosis_ntsm.errors import report
from orthosis_ntsm.ros.env import check_ros_environment
from orthosis_ntsm.ros.env import lock_memory
from orthosis_ntsm.ros.env import node_profile
from orthosis_ntsm.ros.env import request_cpu_affinity
from orthosis_ntsm.ros.env import request_rt_priority
from orthosis_ntsm.ros.env import stop_with_parent
from orthosis_ntsm.ros.ticker import TickDriver
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.duration import Duration
from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor
from rclpy.executors import ExternalShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.executors import TimeoutException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

FLUSH_TIMEOUT = 1.0
"""Longest wait at shutdown for reliable readers to acknowledge our last messages [s]."""


class BatchingExecutor(SingleThreadedExecutor):
    """
    A SingleThreadedExecutor that waits for work at most once every ``pace`` seconds.

    For a node whose callbacks drain their readers (:mod:`orthosis_ntsm.ros.drain`) and
    that is off every control loop, such as the recorder: one wait then serves about
    ``pace`` x 1 kHz messages per topic, instead of one wake-up of the process per
    message. The readers' history (1000 messages) covers the pause many times over.
    """

    def __init__(self, *, context=None, pace: float = 0.01) -> None:
        """Create the executor; ``pace`` [s] is the shortest time between two waits."""
        super().__init__(context=context)
        self.pace = pace
        self._waited = 0.0

    def _wait_for_ready_callbacks(self, *args, **kwargs):
        # rclpy's generator of the ready callbacks of one wait; pause before the wait.
        pause = self._waited + self.pace - time.monotonic()
        if pause > 0.0:
            time.sleep(pause)
        self._waited = time.monotonic()
        yield from super()._wait_for_ready_callbacks(*args, **kwargs)


class TickingExecutor(SingleThreadedExecutor):
    """
    An executor that calls ``tick()`` every ``pace`` seconds and serves the rest less often.

    For a node that takes its readers by hand (:func:`orthosis_ntsm.ros.drain.take_all`),
    such as the recorder: ``tick`` runs straight from a sleep, with no wait set built and no
    task made for it, and the node's timers, services and graph events are served every
    ``serve`` seconds (each ready callback of one wait that does not block). rclpy builds
    its wait set in Python, and one such wait costs more than taking a 10 ms batch.
    """

    def __init__(self, tick: Callable[[], None], *, context=None, pace: float = 0.01,
                 serve: float = 0.1) -> None:
        """Create the executor; ``tick`` runs every ``pace`` [s], the rest every ``serve``."""
        super().__init__(context=context)
        self.tick, self.pace, self.serve = tick, pace, serve
        self._next_tick = self._next_serve = time.monotonic()

    def spin_until_future_complete(self, future: Future, timeout_sec: float | None = None,
                                   ) -> None:
        """Tick and serve until ``future`` is done, the context ends or ``timeout_sec``."""
        end = None if timeout_sec is None or timeout_sec < 0 else time.monotonic() + timeout_sec
        while not future.done() and self._context.ok() and not self._is_shutdown:
            now = time.monotonic()
            if now >= self._next_tick:
                self.tick()
                self._next_tick = max(self._next_tick + self.pace, now)
            if now >= self._next_serve:
                self._serve_ready()
                self._next_serve = max(self._next_serve + self.serve, now)
            wake = min(self._next_tick, self._next_serve)
            if end is not None and wake >= end:
                time.sleep(max(0.0, end - time.monotonic()))
                return
            time.sleep(max(0.0, wake - time.monotonic()))

    def _serve_ready(self) -> None:
        """Run every callback that is ready now (timers, services, graph events)."""
        while True:
            try:
                handler, _, _ = self.wait_for_ready_callbacks(timeout_sec=0)
            except TimeoutException:
                return
            handler()
            if handler.exception() is not None:
                raise handler.exception()


def events_executor(node: Node) -> Executor:
    """Return rclpy's EventsExecutor on ``node``'s context (the default of :func:`spin`)."""
    return EventsExecutor(context=node.context)


SPIN_TIMEOUT = 0.1
"""
How long one turn of the spin loop lasts [s]: how soon a stop request is seen.

A turn spins until a future that nobody completes times out, so it runs every callback
that comes in that time; ``spin_once`` would return after each one, and the loop's own
Python (checking the stop request and the context) would run a few thousand times a
second in a lock-step node.
"""


class StopRequest:
    """SIGINT and SIGTERM set it; the spin loop ends at its next turn, the context intact."""

    def __init__(self) -> None:
        """Start not requested."""
        self.signal: int | None = None

    def __call__(self, signum: int, _frame) -> None:
        """Signal handler: note the stop."""
        self.signal = signum

    def __bool__(self) -> bool:
        """Return True once a stop was requested."""
        return self.signal is not None


def spin(node: Node, make_executor: Callable[[Node], Executor] = events_executor,
         stop: StopRequest | None = None) -> None:
    """
    Spin ``node`` on ``make_executor(node)`` until ``stop`` or the context ends.

    A node with an ``exit_code`` attribute (the player) also ends the spin once it is set.
    """
    stop = StopRequest() if stop is None else stop
    executor = make_executor(node)
    executor.add_node(node)
    # The node's wall-clock ticks run from this loop, not from rclpy timers (ros.ticker).
    driver = TickDriver.of(node)
    driver.start()
    try:
        while node.context.ok() and not stop and getattr(node, 'exit_code', None) is None:
            driver.turn(executor, SPIN_TIMEOUT)
    finally:
        driver.stop()
        # Detach first: a node still attached to an EventsExecutor stays "in use", and
        # destroy_node() then waits for it, spinning at 100 % CPU.
        executor.remove_node(node)
        executor.shutdown()


def node_options(name: str, description: str, specs: Sequence[ParamSpec],
                 ) -> Callable[[Sequence[str]], argparse.Namespace]:
    """Return a ``parse_args`` for a node with no options of its own but ``--help``."""
    def parse_args(argv: Sequence[str]) -> argparse.Namespace:
        parser = argparse.ArgumentParser(
            prog=name, description=description,
            epilog='Parameters (--ros-args -p name:=value or --params-file FILE): '
                   + ', '.join(f'{s.name} [{s.unit or "-"}] default {s.default!r}'
                               for s in specs))
        return parser.parse_args(argv)
    return parse_args


def entry_point(name: str, description: str, specs: Sequence[ParamSpec],
                make_node: Callable[[], Node], **run_options) -> Callable[..., int]:
    """
    Return a node's console-script ``main``: ``--help`` from ``specs``, then :func:`run`.

    ``run_options`` go to :func:`run` (``make_executor``, ``on_exit``).
    """
    parse_args = node_options(name, description, specs)

    def main(args: Sequence[str] | None = None) -> int:
        return run(name, lambda _options: make_node(), parse_args, args, **run_options)
    main.__doc__ = 'Run the node until Ctrl-C, SIGTERM or an external shutdown.'
    return main


def run(name: str, make_node: Callable[[object], Node],
        parse_args: Callable[[Sequence[str]], object],
        args: Sequence[str] | None = None,
        on_exit: Callable[[Node], None] | None = None,
        make_executor: Callable[[Node], Executor] = events_executor) -> int:
    """
    Parse our options, start rclpy, spin the node, and always shut down cleanly.

    ``parse_args`` sees the command line without ROS arguments (so ``--help`` works
    without ROS); ``make_node`` gets its result. SIGINT and SIGTERM both end the spin;
    they are handled here, not by rclpy, so the context is still valid while the node
    finishes (``on_exit``, then its publishers are flushed, then it is destroyed).
    A package error (a bad parameter or scenario) is one line on stderr and exit code 2.
    Returns the node's ``exit_code`` if it has one (a node that finishes by itself), else 0.
    """
    # The stop request first: a signal at any moment from here on ends the run in order
    # (before the node exists, it is never spun), and one during the shutdown is only noted.
    stop = StopRequest()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, stop)
    argv = list(sys.argv if args is None else args)
    options = parse_args(remove_ros_args(argv)[1:])
    try:
        check_ros_environment(os.environ)
        affinity = request_cpu_affinity(os.environ)
        scheduling = request_rt_priority(os.environ)
        parent = stop_with_parent(os.environ)
    except OrthosisError as exc:
        raise SystemExit(report(name, exc)) from None
    # (ok, what) to log once the node exists. A real-time node also keeps its pages in
    # RAM, locked before rclpy maps its own.
    notes = [] if affinity is None else [affinity]
    if parent is not None:
        notes.append((True, parent))
    if scheduling is not None:
        notes += [scheduling, lock_memory()]
    profile_warning = node_profile(os.environ)
    if profile_warning is not None:
        notes.append((False, profile_warning))
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        if stop:
            return
        try:
            node = make_node(options)
        except RCLError as exc:   # e.g. ROS_SECURITY_ENABLE on a DDS without security
            raise OrthosisError(f'cannot create the node: {one_line(exc)}') from None
        for ok, what in notes:
            # Two call sites: rclpy refuses one call site logging at two severities.
            if ok:
                node.get_logger().info(what)
            else:
                node.get_logger().warning(what)
        # Start-up objects (modules, the node, its scenario) into the permanent generation:
        # a full collection then scans only what the run allocates. Measured in the
        # controller: 10-15 ms per full collection before, 0.002 ms after; such a pause
        # is ten missed periods of a 1 kHz loop.
        gc.collect()
        gc.freeze()
        spin(node, make_executor, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except OrthosisError as exc:
        raise SystemExit(report(name, exc)) from None
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            flush_publishers(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return getattr(node, 'exit_code', None) or 0


def flush_publishers(node: Node, timeout: float = FLUSH_TIMEOUT) -> None:
    """
    Wait (up to ``timeout`` in all) until every reliable reader has our messages.

    A message not yet acknowledged dies with its writer: without this, a recorder a little
    behind lost the last 0.2 s of a lock-step run's topics when the nodes stopped before it.
    """
    deadline = time.monotonic() + timeout
    for publisher in list(node.publishers):
        left = deadline - time.monotonic()
        if left <= 0.0:
            return
        try:
            publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        except (RCLError, InvalidHandle):
            pass
