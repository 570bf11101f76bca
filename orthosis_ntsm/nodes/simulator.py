# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The ``orthosis_sim`` node: the simulated orthosis and wearer as a ROS 2 driver.

A thin shell over the pure simulator core (:class:`orthosis_sim.world.SimCore`, shared with
the offline :func:`orthosis_sim.closed_loop.simulate`) and its rules
(:mod:`orthosis_sim.stepping`). ``mode:=lockstep`` (doc/lockstep.md), once activated
(``~/start``, the lifecycle activate or ``autostart``), advances one control period per
``current_command`` (its ``command_message`` form) and publishes ``joint_states``,
``human_torque`` and /clock (:mod:`orthosis_ntsm.nodes.sim_clock`), serialized;
``mode:=realtime`` integrates on the wall clock and holds the last command, 0 A after
``command_timeout`` (doc/simulator.md). ``joint_states`` carries what a drive reports
(:mod:`orthosis_sim.sensor`), or with ``ideal_sensing`` the plant's exact state. The
lifecycle transitions are :class:`orthosis_ntsm.ros.sim_lifecycle.SimLifecycle`.
"""

from __future__ import annotations

from operator import attrgetter
import time

from diagnostic_msgs.msg import DiagnosticArray
from orthosis_ntsm.bag.cdr import CommandCodec
from orthosis_ntsm.bag.cdr import encode_float64
from orthosis_ntsm.bag.cdr import JointStateEncoder
from orthosis_ntsm.core.command import CommandForm
from orthosis_ntsm.core.param_sets import SimParams
from orthosis_ntsm.core.params import check_tick_timing
from orthosis_ntsm.core.params import SIM_PARAMS
from orthosis_ntsm.core.topics import CURRENT_COMMAND
from orthosis_ntsm.core.topics import HUMAN_TORQUE
from orthosis_ntsm.core.topics import JOINT_STATES
from orthosis_ntsm.core.topics import RECORDER_PROGRESS
from orthosis_ntsm.core.topics import SIM_NODE
from orthosis_ntsm.core.watchdog import PUBLISHER_CHECK_PERIOD
from orthosis_ntsm.errors import OrthosisError
from orthosis_ntsm.nodes.sim_clock import LockstepClock
from orthosis_ntsm.ros import lifecycle
from orthosis_ntsm.ros import node_main as ros_node_main
from orthosis_ntsm.ros import param_gate
from orthosis_ntsm.ros import qos
from orthosis_ntsm.ros.diagnostics import DIAGNOSTICS
from orthosis_ntsm.ros.diagnostics import diagnostics_timer
from orthosis_ntsm.ros.diagnostics import log_lines
from orthosis_ntsm.ros.diagnostics import status_array
from orthosis_ntsm.ros.drain import create_draining_subscription
from orthosis_ntsm.ros.drain import drain
from orthosis_ntsm.ros.interfaces import command_type
from orthosis_ntsm.ros.sim_lifecycle import SimLifecycle
from orthosis_sim.scenario import load_scenario
from orthosis_sim.stepping import CommandHold
from orthosis_sim.stepping import CommandSource
from orthosis_sim.stepping import hold_note
from orthosis_sim.stepping import Note
from orthosis_sim.stepping import RecorderPacing
from orthosis_sim.stepping import skip_note
from orthosis_sim.stepping import StallRepublish
from orthosis_sim.stepping import status
from orthosis_sim.stepping import StepBook
from orthosis_sim.world import SimCore
from rclpy.clock import Clock as RosClock
from rclpy.clock_type import ClockType
from rclpy.lifecycle import LifecycleNode
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger


class OrthosisSim(SimLifecycle, LifecycleNode):
    """Simulated knee orthosis: joint_states out, current_command in, lock-step or real time."""

    def __init__(self, node_name: str = SIM_NODE, **kwargs) -> None:
        """Declare the parameters and check them and the scenario; ``autostart``: start."""
        super().__init__(node_name, **kwargs)
        self.params = params = param_gate.declare_params(self, SimParams)
        self._gate = param_gate.ParameterGate(self, SimParams, on_change=self._on_change)
        self._interfaces = lifecycle.Interfaces(self)
        self.configure_error: OrthosisError | None = None
        self._tick_timer = self._stall_timer = None
        self.command_source = CommandSource(CURRENT_COMMAND)
        """More than one publisher on current_command: no command is applied."""
        self._build(params)         # a bad scenario or tick timing: one line, exit 2
        lifecycle.begin(self, params.autostart, activate=True)

    def _build(self, params: SimParams) -> None:
        """Load the scenario and book a run at its start (a fresh plant at t0)."""
        self.mode, self.joint_name = params.mode, params.joint_name
        scenario = load_scenario(params.scenario)
        if params.ideal_sensing:
            scenario = scenario.with_ideal_sensing()
        self.core = SimCore(scenario)
        self.sensing = scenario.sensing()
        """What joint_states carries (the manifest and diagnostics say it too)."""
        self._tick_timing = (params.tick_offset, params.tick_spin)
        check_tick_timing(self.core.period, *self._tick_timing)
        self.book = StepBook(self.core.period, round(params.time_origin * 1e9), params.duration)
        """Steps, time, phase and command counts of the run."""
        self._hold = CommandHold(params.command_timeout)
        self._stall = StallRepublish(params.stall_timeout)
        self._effort = 0.0           # actuator torque over the last period [N m]
        self._last_state: tuple[int, bytes] | None = None   # what a stall republishes
        self._state_encoders = {n: JointStateEncoder((self.joint_name,), 1, n, 1) for n in (0, 1)}
        """joint_states are published serialized, by number of velocities (empty or one)."""
        self.pacing = RecorderPacing(round(params.recorder_lead * 1e9))
        """Lock-step: commands held while the recorder is behind."""
        self.paused: list[float] | None = None
        """Deactivated after the start: the lock-step commands waiting for activate."""

    # -- interfaces (created by configure, ros/sim_lifecycle.py) -----------------------

    def _create_interfaces(self, params: SimParams) -> None:
        output_qos = qos.LOCKSTEP_DATA_QOS if self.mode == 'lockstep' else qos.DATA_QOS
        self._joint_pub = self.create_publisher(JointState, JOINT_STATES, qos.own(output_qos),
                                                qos_overriding_options=qos.overridable())
        self._human_pub = self.create_publisher(Float64, HUMAN_TORQUE, output_qos)
        self.clock = (LockstepClock(self, params.clock_peers, output_qos)
                      if self.mode == 'lockstep' and params.publish_clock else None)
        """Lock-step: /clock, with clock_peers the oldest of all legs' times; else None."""
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self._codec = CommandCodec(CommandForm.of(params))   # the controller's form
        self._command_sub = create_draining_subscription(
            self, command_type(self._codec.form), CURRENT_COMMAND, self._on_command,
            qos.own(qos.DATA_QOS), raw=True, qos_overriding_options=qos.overridable())
        self.create_subscription(Clock, RECORDER_PROGRESS, self._on_recorder_progress,
                                 qos.PROGRESS_QOS)
        self.create_service(Trigger, '~/start', self._on_start)
        self._steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self._diagnostics_timer = diagnostics_timer(
            self, params.diagnostics_rate_hz, self.publish_diagnostics, self._steady)
        self._tick_timer = self._stall_timer = None
        self.create_timer(PUBLISHER_CHECK_PERIOD, self._check_publishers, clock=self._steady)

    def _on_change(self, names: set[str]) -> None:
        self.params = params = param_gate.read_params(self, SimParams)
        self.book.duration = params.duration
        self._hold.timeout = params.command_timeout
        self.pacing.lead_ns = round(params.recorder_lead * 1e9)
        if 'diagnostics_rate_hz' in names:
            self._diagnostics_timer = diagnostics_timer(
                self, params.diagnostics_rate_hz, self.publish_diagnostics, self._steady,
                replaces=self._diagnostics_timer)
        if 'stall_timeout' in names:
            self._stall.timeout = params.stall_timeout
            if self._stall_timer is not None:
                self.destroy_timer(self._stall_timer)
                self._stall_timer = self.create_timer(self._stall.timeout, self._check_stall)

    # -- state (tests, diagnostics) ---------------------------------------------------

    recorder_waits = property(attrgetter('pacing.waits'), doc='Commands held for the recorder.')
    time_ns = property(attrgetter('book.time_ns'), doc='Sim time [ns] of the current state.')
    scenario_time = property(attrgetter('book.scenario_time'), doc='Scenario time t [s] now.')
    started = property(attrgetter('book.started'), doc='True once started.')
    finished = property(attrgetter('book.finished'), doc='True once duration was reached.')
    phase = property(attrgetter('book.phase'), doc="'waiting', 'running' or 'finished'.")
    commands = property(attrgetter('book.commands'), doc='Commands received.')
    rejected = property(attrgetter('book.rejected'), doc='Commands refused.')
    stalls = property(attrgetter('_stall.stalls'), doc='Times the state went out again (stall).')

    # -- lock-step (commands step the plant); real time below --------------------------

    def _on_command(self, data: bytes) -> None:
        wall = time.monotonic()
        self._stall.heard(wall)
        current, finite = self.book.take_command(self._codec.decode(data))
        if not finite:
            self.get_logger().warning(
                f'current_command {self._codec.describe(data)} is not one finite value: '
                'refused, applying 0 A', throttle_duration_sec=1.0)
        if self.command_source.admit(current) is None:
            self.book.rejected += 1
            if self.mode == 'realtime':
                self._hold.receive(0.0, wall)
            return
        if self.paused is not None:       # deactivated: the plant is held
            if self.mode == 'realtime':
                self.book.rejected += 1
            else:
                self.paused.append(current)
            return
        if self.mode == 'realtime':
            self._hold.receive(current, wall)
            return
        if not self.book.stepping:
            self.book.rejected += 1
            return
        if not self.pacing.hold(current, self.time_ns, wall):
            self._step(current)

    def _step(self, current: float) -> None:
        """Lock-step: advance one period with ``current`` and publish the new state."""
        if self.finished:
            self.book.rejected += 1
            return
        self._advance(current)
        self._publish_state()
        if self.book.end_reached():
            self._finish()

    def _on_recorder_progress(self, msg: Clock) -> None:
        self.pacing.progress(Time.from_msg(msg.clock).nanoseconds, time.monotonic())
        # The held commands, in order, while the recorder keeps up.
        while self.paused is None and (current := self.pacing.release(self.time_ns)) is not None:
            self._step(current)

    def _check_stall(self) -> None:
        republish, note = self._stall.check(time.monotonic(), self.pacing, self.scenario_time,
                                            self.finished)
        self._log(note)
        if republish:
            self._publish_state(repeat=True)

    def _log(self, note: Note | None) -> None:
        if note is not None:
            log_lines(self.get_logger(), [note])

    def _check_publishers(self) -> None:
        change = self.command_source.update(self.count_publishers(CURRENT_COMMAND))
        if change is not None:
            self._log((2, change[1] + '; no command is applied') if change[0] else (0, change[1]))
            self.publish_diagnostics()

    # -- real time -----------------------------------------------------------------------

    def _on_tick(self) -> None:
        drain(self._command_sub, self._on_command)   # delivered, not yet dispatched
        now_ns = time.time_ns()
        current, changed = self._hold.applied(time.monotonic())
        current = 0.0 if self.command_source.conflict else current
        self._log(hold_note(self._hold, changed))
        due, skipped = self.book.catch_up(now_ns)
        self._log(skip_note(due, skipped))
        for _ in range(due):
            self._advance(current)
            if self.book.end_reached():
                break
        self._publish_state()
        if self.book.end_reached():
            self._finish()

    def _advance(self, current: float) -> None:
        """Advance the core by one control period with ``current`` held."""
        self._effort = self.core.step(current, self.book.advance())

    def _finish(self) -> None:
        self.book.finished = True
        if self._tick_timer is not None:
            self._tick_timer.cancel()
            self._tick_timer = None
        self.get_logger().info(self.book.finish_line())
        self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        """Publish the simulator's status on /diagnostics."""
        level, message = status(self.book, self.mode, self._hold, self.command_source.problem)
        if self.paused is not None:
            message = f'inactive: plant held at t = {self.scenario_time:.6f} s; {message}'
        values = (('phase', self.phase), ('mode', self.mode), ('scenario', self.core.name),
                  ('sensing', self.sensing['sensing']),
                  *self.book.values(), ('stalls', self.stalls),
                  ('recorder_waits', self.recorder_waits),
                  ('command_publishers', self.command_source.count),
                  ('lifecycle', 'active' if self.started and self.paused is None
                   else 'inactive'))
        self._diagnostics_pub.publish(status_array(
            self, 'simulator', level, message, self.joint_name, values))

    def _publish_state(self, repeat: bool = False) -> None:
        """
        Publish joint_states, /clock (lock-step) and human_torque of the current state.

        ``repeat``: the last joint_states as it was (no new encoder sample: a stall never
        changes the noise sequence) and /clock again, no human_torque.
        """
        if not repeat or self._last_state is None:
            position, velocity = self.core.reading
            velocities = () if velocity is None else (velocity,)
            self._last_state = (self.time_ns, self._state_encoders[len(velocities)].encode(
                self.time_ns, (position,), velocities, (self._effort,)))
        stamp_ns, state = self._last_state
        self._joint_pub.publish(state)
        if self.clock is not None:
            self.clock.state(stamp_ns, repeat)
        if not repeat:
            self._human_pub.publish(encode_float64(self.core.tau_human))


main = ros_node_main.entry_point(
    SIM_NODE,
    'Simulated knee orthosis and wearer: publishes joint_states and '
    'human_torque (and /clock in lock-step), subscribes current_command; '
    'service ~/start (std_srvs/Trigger); a lifecycle node (~/change_state, ~/get_state).',
    SIM_PARAMS, OrthosisSim, on_exit=lifecycle.finalize)
"""Run the node until Ctrl-C, SIGTERM or an external shutdown."""

if __name__ == '__main__':
    main()
