# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
One experiment run: start the node processes, connect, start, follow, stop.

The simulator and the controller are lifecycle nodes: the runner configures both, waits
for the graph, activates the simulator (the run starts) and then the controller (refused
until its first joint state is in; asked again every ``ACTIVATE_RETRY``), and at the end
deactivates and shuts down the controller, then the simulator, before stopping the
processes. Every wait here ends on an event: a graph event or a process exit (graph
wait), a service response, a simulator status on /diagnostics or a wall timer (run), a
process exit (stop). A process exit is seen by a watcher thread that triggers a guard condition,
so a node that dies wakes the runner at once.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import signal
import time
from typing import Callable

from lifecycle_msgs.srv import ChangeState
from orthosis_ntsm.bag import manifest as run_manifest
from orthosis_ntsm.core.topics import CLOCK
from orthosis_ntsm.core.topics import CONTROLLER_NODE
from orthosis_ntsm.core.topics import CONTROLLER_STATE
from orthosis_ntsm.core.topics import CURRENT_COMMAND
from orthosis_ntsm.core.topics import HUMAN_TORQUE
from orthosis_ntsm.core.topics import JOINT_STATES
from orthosis_ntsm.core.topics import RECORDER_NODE
from orthosis_ntsm.core.topics import RECORDER_PROGRESS
from orthosis_ntsm.core.topics import REFERENCE
from orthosis_ntsm.core.topics import SIM_NODE
from orthosis_ntsm.core.topics import TRAJECTORY_NODE
from orthosis_ntsm.ros.diagnostics import DIAGNOSTICS
from orthosis_ntsm.runner.graph import Link
from orthosis_ntsm.runner.graph import make_executor
from orthosis_ntsm.runner.graph import RunError
from orthosis_ntsm.runner.graph import RunnerNode
from orthosis_ntsm.runner.procs import NodeProcess
from orthosis_ntsm.runner.procs import NodeSpec
from orthosis_ntsm.runner.procs import stop
import rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

STALL_LIMIT = 30.0
"""A lock-step run whose simulated time does not move for this many wall seconds fails."""

GRAPH_TIMEOUT = 60.0
"""Longest wait for the graph to connect [s] (four Python processes on a loaded machine)."""

RECORDED_TIMEOUT = 30.0
"""
Lock-step: the longest wait [s] after the last step for the recorder to report it.

The simulator may run up to its ``recorder_lead`` (250 ms of sim time) ahead of the recorder,
so the nodes stop only once ``recorder_progress`` (how far the slowest per-step topic is
recorded, :class:`orthosis_ntsm.bag.log_time.StepProgress`) has reached the last step. A
recorder that does not get there in this time is named, and the bag check then says what is
missing.
"""


def recorded_through(progress_ns: int | None, last_ns: int, period_ns: int = 0) -> bool:
    """
    Return True once the recorder's progress [ns] is within ``period_ns`` of the last step.

    A message is logged at the newest /clock the recorder received before it, and a
    simulator publishes its joint_states (a leg without /clock all its messages) before the
    /clock of their step, so a per-step topic's last message may be logged one period
    before the last step. At most that one message is then still on its way: the
    publishers' flush at the stop (:func:`orthosis_ntsm.ros.node_main.flush_publishers`)
    waits until the recorder's reader has it, and the recorder's close writes it.
    """
    return progress_ns is not None and progress_ns >= last_ns - period_ns


ACTIVATE_RETRY = 0.02
"""Wall seconds between two activate requests to a controller still without data."""

ACTIVATE_TIMEOUT = 10.0
"""Longest time the controller may refuse to activate after the simulator started [s]."""

TEARDOWN_TIMEOUT = 5.0
"""Longest wait for one deactivate or shutdown at the end of a run [s]."""


def expected_links(namespace: str, lockstep: bool,
                   recorded: tuple[str, ...] | None = None) -> list[Link]:
    """Return every publisher -> subscriber pair the run needs, with absolute names."""
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''

    def node(name: str) -> str:
        return f'{ns}/{name}'

    def topic(name: str) -> str:
        return name if name.startswith('/') else f'{ns}/{name}'

    sim, ctl, traj, rec = (node(SIM_NODE), node(CONTROLLER_NODE), node(TRAJECTORY_NODE),
                           node(RECORDER_NODE))
    links = [Link(topic(JOINT_STATES), sim, ctl), Link(topic(REFERENCE), traj, ctl),
             Link(topic(CURRENT_COMMAND), ctl, sim)]
    for name, publisher in ((JOINT_STATES, sim), (REFERENCE, traj), (CURRENT_COMMAND, ctl),
                            (CONTROLLER_STATE, ctl), (HUMAN_TORQUE, sim)):
        if recorded is None or name in recorded:
            links.append(Link(topic(name), publisher, rec))
    if lockstep:   # the controller ticks on the joint_states stamps (tick_source)
        links += [Link(CLOCK, sim, traj), Link(CLOCK, sim, rec)]
    return links


def kind(key: str) -> str:
    """Return the kind of a node key: 'sim' of 'sim' and of 'left/sim'."""
    return key.rpartition('/')[2]


def of_kind(keys, wanted: str) -> list[str]:
    """Return the keys (node keys, or a dict's) of kind ``wanted``, in order."""
    return [key for key in keys if kind(key) == wanted]


def managed_nodes(namespace: str, legs: list[str] | None, sim: str,
                  controller: str) -> dict[str, str]:
    """Return node key -> name of the lifecycle nodes: each leg's, or the one loop's."""
    if not legs:
        return {'sim': sim, 'controller': controller}
    ns = '/' + namespace.strip('/')
    return {f'{leg}/{key}': f'{ns}/{leg}/{name}' for leg in legs
            for key, name in (('sim', SIM_NODE), ('controller', CONTROLLER_NODE))}


def legs_links(namespace: str, legs: list[str], lockstep: bool) -> list[Link]:
    """
    Return the links of a run with ``legs``: each leg's loop and one recorder in ``namespace``.

    In lock-step the first leg's simulator publishes /clock to the trajectory publishers, the
    recorder and (several legs) the controllers, and reads the other simulators'
    joint_states.
    """
    ns = '/' + namespace.strip('/')
    rec = f'{ns}/{RECORDER_NODE}'
    owner = f'{ns}/{legs[0]}/{SIM_NODE}'
    links = []
    for leg in legs:
        loop = expected_links(f'{ns}/{leg}', False, recorded=())
        links += loop
        sim, ctl, traj = (f'{ns}/{leg}/{name}'
                          for name in (SIM_NODE, CONTROLLER_NODE, TRAJECTORY_NODE))
        for name, publisher in ((JOINT_STATES, sim), (REFERENCE, traj), (CURRENT_COMMAND, ctl),
                                (CONTROLLER_STATE, ctl), (HUMAN_TORQUE, sim)):
            links.append(Link(f'{ns}/{leg}/{name}', publisher, rec))
        if lockstep:
            links.append(Link(CLOCK, owner, traj))
            if len(legs) > 1:   # several legs: the controllers tick on /clock
                links.append(Link(CLOCK, owner, ctl))
            if sim != owner:
                links.append(Link(f'{ns}/{leg}/{JOINT_STATES}', sim, owner))
    if lockstep:
        links.append(Link(CLOCK, owner, rec))
    return links


class Session:
    """Processes and the runner node of one run."""

    def __init__(self, args: argparse.Namespace, specs: list[NodeSpec], env: dict[str, str],
                 log_dir: Path, duration: float, log: Callable[[str], None],
                 period: float = 0.001) -> None:
        """Keep what the run needs (``period``: the control period [s]); start nothing."""
        self.args = args
        self.specs = specs
        self.env = env
        self.log_dir = log_dir
        self.duration = duration
        self.period_ns = round(period * 1e9)
        self.log = log
        self.lockstep = args.mode == 'lockstep'
        self._legs_ns = args.namespace.strip('/') or 'rehab'
        """The namespace above the legs of a run with ``args.legs``."""
        self.procs: dict[str, NodeProcess] = {}
        self.dead: list[NodeProcess] = []
        self.interrupted: str | bool = False
        """False, or the name of the signal that interrupted the run."""
        self._stopping = False
        self._future: Future | None = None
        self.node: RunnerNode | None = None
        self._status: dict[str, str] | None = None
        self._status_handler: Callable[[dict[str, str]], None] | None = None
        self._recorded: Future | None = None
        self._last_ns = 0
        self._managed: dict[str, str] = {}

    # -- events ------------------------------------------------------------------------

    def _on_exit(self, proc: NodeProcess) -> None:
        """Watcher thread: a node process ended."""
        if not proc.stopping:
            self.dead.append(proc)
            if self.node is not None:
                self._alarm.trigger()

    def _on_alarm(self) -> None:
        if self.node is not None:
            self.node._on_graph_event()
        if self._future is not None and not self._future.done():
            try:
                self.alive()
            except RunError as exc:
                self._future.set_exception(exc)

    def _on_signal(self, signum: int, _frame) -> None:
        if self._stopping:
            return   # the nodes are being stopped already; the run ends as it is
        self.interrupted = signal.Signals(signum).name
        self._alarm.trigger()

    def alive(self) -> None:
        """Raise RunError naming the first node that died, or if the user interrupted."""
        if self.dead:
            proc = self.dead[0]
            raise RunError(f'node {proc.name} (pid {proc.pid}) died with exit code '
                           f'{proc.returncode}; its log {proc.log_path} ends with:\n'
                           + proc.tail())
        if self.interrupted:
            raise RunError('interrupted by a signal')

    # -- phases --------------------------------------------------------------------------

    def run(self, manifest: dict) -> int:
        """Run the experiment, filling ``manifest``; return the exit code."""
        rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
        self.node = RunnerNode()
        self._alarm = self.node.create_guard_condition(self._on_alarm)
        executor = make_executor()
        executor.add_node(self.node)
        previous = {sig: signal.signal(sig, self._on_signal)
                    for sig in (signal.SIGINT, signal.SIGTERM)}
        code = 1
        try:
            code = self._run(executor, manifest)
        except RunError as exc:
            if self.interrupted:
                # Ctrl-C or SIGTERM: stop in order and keep what was recorded; not a failure.
                manifest['interrupted'] = self.interrupted
                self.log(f'interrupted by {self.interrupted}: stopping the nodes; the bag '
                         'keeps the run up to here')
                code = 0
            else:
                manifest['failure'] = str(exc)
                self.log(f'FAILED: {exc}')
        finally:
            self._stopping = True
            self._stop_all(executor, manifest)
            executor.shutdown()
            self.node.destroy_node()
            rclpy.try_shutdown()
            # The caller's few last steps (bag check, manifest) run to their end; a signal
            # in them changes nothing.
            for sig in previous:
                signal.signal(sig, signal.SIG_IGN)
        if manifest.get('failure'):
            code = 1
        manifest['status'] = ('interrupted' if self.interrupted else
                              'ok' if code == 0 else 'failed')
        return code

    def _run(self, executor, manifest: dict) -> int:
        for spec in self.specs:
            proc = NodeProcess(spec, self.env, self.log_dir, self._on_exit)
            self.procs[spec.key] = proc
            self.log(f'started {proc.name} pid {proc.pid} (log {proc.log_path})')
        manifest['nodes'] = {key: {'name': p.name, 'pid': p.pid, 'command': p.command,
                                   'log': str(p.log_path)} for key, p in self.procs.items()}
        legs = getattr(self.args, 'legs', None)
        links = (legs_links(self._legs_ns, legs, self.lockstep) if legs else
                 expected_links(self.args.namespace, self.lockstep))
        sim_fqn = links[0].publisher
        self._managed = managed_nodes(self._legs_ns, legs, sim_fqn, links[0].subscriber)
        took = self.node.wait_for_graph(
            executor, [], [f'{fqn}/change_state' for fqn in self._managed.values()],
            self.alive, GRAPH_TIMEOUT, service_type=ChangeState)
        for key in self._managed:
            self._transition(executor, key, 'configure')
        if self.lockstep:
            # The simulator's status (2 Hz, and at once when it reaches the duration) is
            # how the runner follows a lock-step run: a /clock subscription would add a
            # 1 kHz reader to the loop.
            self.node.follow_status(sim_fqn, self._on_status)
            rec_ns = (f'/{self._legs_ns}' if legs
                      else links[0].topic.rsplit('/', 1)[0])
            self.node.follow_progress(f'{rec_ns}/{RECORDER_PROGRESS}', self._on_progress)
            links.append(Link(DIAGNOSTICS, sim_fqn, self.node.get_fully_qualified_name()))
        took += self.node.wait_for_graph(executor, links, [], self.alive, GRAPH_TIMEOUT)
        self.log(f'graph connected in {took:.2f} s ({len(links)} links)')
        manifest['graph_connect_s'] = took
        manifest[run_manifest.PARAMETERS] = self.parameters(executor)
        # The other legs first: the owner of /clock then hears their first states at once.
        sims = sorted(of_kind(self._managed, 'sim'), key=lambda key: self._managed[key] == sim_fqn)
        for key in sims:
            self._transition(executor, key, 'activate')
        wall_start = time.monotonic()
        self.log(f"activated {', '.join(self._managed[key] for key in sims)}: started "
                 f'{self.args.mode}')
        for key in of_kind(self._managed, 'controller'):
            self._activate_controller(executor, key)
            self.log(f'activated {self._managed[key]} after '
                     f'{time.monotonic() - wall_start:.3f} s')
        # Real time: the trajectory keeps the time of its first tick as its origin. Moving
        # its time_origin to the simulator's t0 now would step the reference by the graph's
        # start-up time, and the controller's reference guard faults on a step (seen: a
        # 0.21 rad step latched FAULT at the start of a real-time soak).
        self._follow(executor, wall_start)
        if self.lockstep:
            self._wait_recorded(executor)
        wall = time.monotonic() - wall_start
        manifest['wall_time_s'] = wall
        manifest['realtime_factor'] = self.duration / wall if wall > 0 else None
        self.log(f'done: {self.duration:g} s simulated in {wall:.2f} s wall '
                 f'({self.duration / wall:.2f}x real time)')
        manifest[run_manifest.PARAMETERS].update(self.parameters(executor))
        if self._status is not None:
            manifest['simulator_status'] = dict(self._status)   # steps, stalls, waits, ...
        return 0

    # -- lifecycle -----------------------------------------------------------------------

    def _transition(self, executor, key: str, transition: str,
                    timeout: float = 10.0) -> None:
        """Request ``transition`` of the managed node ``key``; raise RunError if refused."""
        fqn = self._managed[key]
        if not self.node.change_state(executor, fqn, transition, timeout):
            proc = self.procs[key]
            raise RunError(f'{fqn} refused to {transition}; its log {proc.log_path} ends '
                           'with:\n' + proc.tail())

    def _activate_controller(self, executor, key: str) -> None:
        """Activate the controller ``key`` once it has a valid joint state and reference."""
        fqn = self._managed[key]
        deadline = time.monotonic() + ACTIVATE_TIMEOUT
        while not self.node.change_state(executor, fqn, 'activate'):
            self.alive()
            if time.monotonic() > deadline:
                self._transition(executor, key, 'activate')   # raises, with the log
                return
            executor.spin_until_future_complete(Future(), timeout_sec=ACTIVATE_RETRY)

    def _wind_down(self, executor) -> None:
        """Deactivate and shut down the controllers, then the simulators; log what fails."""
        for key in of_kind(self._managed, 'controller') + of_kind(self._managed, 'sim'):
            proc = self.procs.get(key)
            if proc is None or proc.returncode is not None or key not in self._managed:
                continue
            for transition in ('deactivate', 'shutdown'):
                if transition == 'shutdown':
                    proc.stopping = True        # it exits once finalized
                try:
                    if not self.node.change_state(executor, self._managed[key], transition,
                                                  TEARDOWN_TIMEOUT) and transition == 'shutdown':
                        self.log(f'{self._managed[key]} refused to shut down')
                except RunError as exc:
                    self.log(f'{self._managed[key]}: {transition} not done: {exc}')
                    break

    def _on_status(self, values: dict[str, str]) -> None:
        self._status = values
        if self._status_handler is not None:
            self._status_handler(values)

    def _on_progress(self) -> None:
        if self._recorded is not None and not self._recorded.done() and recorded_through(
                self.node.progress_ns, self._last_ns, self.period_ns):
            self._recorded.set_result(True)

    def _wait_recorded(self, executor, timeout: float = RECORDED_TIMEOUT) -> bool:
        """
        Lock-step: return once the recorder reports the simulator's last step (True).

        After ``timeout`` [s] say how far it got and return False; a node that dies or a
        signal raises RunError.
        """
        self._last_ns = int(self._status['time_ns'])
        self._recorded = Future()
        self._on_progress()
        deadline = time.monotonic() + timeout
        while not self._recorded.done() and time.monotonic() < deadline:
            self.alive()
            executor.spin_once(timeout_sec=0.1)
        self.alive()
        if self._recorded.done():
            return True
        got = self.node.progress_ns
        self.log(f'the recorder has reported up to '
                 f"{'nothing' if got is None else f't = {got / 1e9:.3f} s'} after {timeout:g} s,"
                 f' not the last step at t = {self._last_ns / 1e9:.3f} s; stopping anyway')
        return False

    def _follow(self, executor, wall_start: float) -> None:
        """Return when the run has lasted its duration; raise RunError if it fails."""
        self._future = Future()
        state = {'second': 0, 't': None, 'moved': time.monotonic()}

        def report(t: float) -> None:
            wall = time.monotonic() - wall_start
            self.log(f't = {t:.0f} s / {self.duration:g} s ({t / wall:.2f}x real time)')

        def on_status(values: dict[str, str]) -> None:
            t = float(values.get('t', 'nan'))
            if t != state['t']:
                state['t'], state['moved'] = t, time.monotonic()
            while state['second'] + 1 <= t and state['second'] + 1 < self.duration:
                state['second'] += 1
                report(state['second'])
            if values.get('phase') == 'finished' and not self._future.done():
                self._future.set_result(True)

        def on_wall() -> None:
            elapsed = time.monotonic() - wall_start
            if self.lockstep:
                if time.monotonic() - state['moved'] > STALL_LIMIT:
                    self._future.set_exception(RunError(
                        f'simulated time has not moved for {STALL_LIMIT:g} s'))
                return
            if elapsed >= self.duration:
                if not self._future.done():
                    self._future.set_result(True)
            else:
                report(elapsed)

        timers = [self.node.create_timer(1.0, on_wall)]
        if self.lockstep:
            self._status_handler = on_status
            if self._status is not None:
                on_status(self._status)   # the simulator may have finished already
        else:
            timers.append(self.node.create_timer(self.duration, on_wall))
        self._on_alarm()
        try:
            while not self._future.done():
                executor.spin_once(timeout_sec=1.0)
            self._future.result()
        finally:
            self._status_handler = None
            for timer in timers:
                self.node.destroy_timer(timer)

    def parameters(self, executor) -> dict[str, dict]:
        """Return ``{node fqn: {name: value}}`` of every live node."""
        ns = self._legs_ns if getattr(self.args, 'legs', None) else self.args.namespace.strip('/')
        result = {}
        for key, proc in self.procs.items():
            if proc.returncode is not None:
                continue
            leg = key.rpartition('/')[0]
            path = f'{ns}/{leg}'.strip('/') if leg else ns
            fqn = f'/{path}/{proc.name}' if path else f'/{proc.name}'
            try:
                result[fqn] = self.node.parameters(executor, fqn)
            except RunError as exc:
                self.log(f'parameters of {fqn} not read: {exc}')
        return result

    def _stop_all(self, executor, manifest: dict) -> None:
        """
        Stop the nodes and record exit codes and leftovers.

        The controller goes first: stopped after the simulator, its stall watchdog would
        fault and publish 0 A until its own stop, and those commands would land in the bag.
        The recorder goes last, so the bag is complete.
        """
        if not self.procs:
            return
        self._wind_down(executor)
        waves = [of_kind(self.procs, 'controller'),
                 [key for key in self.procs if kind(key) not in ('controller', 'recorder')],
                 ['recorder']]
        for wave in waves:
            procs = [self.procs[key] for key in wave if key in self.procs]
            if procs:
                self.log('stopping ' + ', '.join(p.name for p in procs))
                stop(procs, log=self.log)
        # Named as their logs: ntsm_controller, or left_ntsm_controller with several legs.
        manifest['exit_codes'] = {p.log_path.stem: p.returncode for p in self.procs.values()}
        manifest['orphans'] = [p.log_path.stem for p in self.procs.values() if p.group_alive()]
        manifest['died'] = [p.log_path.stem for p in self.dead]
        dead = {p.log_path.stem for p in self.dead}
        bad = {name: code for name, code in manifest['exit_codes'].items()
               if code not in (0, -signal.SIGINT) and name not in dead}
        manifest['shutdown_errors'] = bad
        if bad:
            # A node that fails while stopping (after the run's data are in) is reported
            # but does not fail the run; a node that dies during the run does.
            self.log(f'WARNING: nodes exited with errors after SIGINT: {bad} (see their logs)')
        self.log('exit codes: ' + ', '.join(
            f'{name} {code}' for name, code in manifest['exit_codes'].items()))
