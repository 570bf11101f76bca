# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The ``ntsm_controller`` node: a thin ROS shell around the core controller and safety layer.

Each tick of a timer on the node's clock (``rate_hz``; sim time works), the core
:class:`orthosis_ntsm.core.control_loop.ControlLoop` takes the joint state and the reference,
runs the controller and the :class:`orthosis_ntsm.core.safety.SafetySupervisor`; the node
publishes ``current_command`` (its ``command_message`` form) and ``controller_state``,
serialized. Sim time follows the pending-tick rule (:mod:`orthosis_ntsm.core.lockstep`), its
ticks from /clock or (``tick_source:=joint_states``) the joint_states stamps; in real time a
tick never waits (:mod:`orthosis_ntsm.ros.ticker`). Parameter changes are checked by the core
and act at the next tick; start-only ones are refused. Watchdogs on the steady clock
(:mod:`orthosis_ntsm.ros.controller_watchdogs`) latch FAULT when joint states and ticks stop
(``state_stalled``) or a second publisher appears on ``current_command``.

A managed (lifecycle) node (:mod:`orthosis_ntsm.ros.controller_lifecycle`, doc/nodes.md):
configure checks the parameters and creates the interfaces, activate enables with the checks
of ``~/enable``, deactivate gives 0 A on the next tick. A latched FAULT or ESTOP is never
cleared by a transition alone, only by ``~/enable true`` with fresh valid data. ``autostart``
configures at once and activates as soon as the checks pass.
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
from orthosis_ntsm.bag.cdr import CommandCodec
from orthosis_ntsm.bag.cdr import Float64ArrayEncoder
from orthosis_ntsm.bag.cdr import JointStateDecoder
from orthosis_ntsm.core.command import CommandForm
from orthosis_ntsm.core.control_loop import ControlLoop
from orthosis_ntsm.core.control_loop import overdue_line
from orthosis_ntsm.core.control_loop import STALL_CHECK_PERIOD
from orthosis_ntsm.core.controller_schedule import DiagnosticsSchedule
from orthosis_ntsm.core.controller_schedule import StallZeroOutput
from orthosis_ntsm.core.controller_state import STATE_FIELDS
from orthosis_ntsm.core.lockstep import TickDecision
from orthosis_ntsm.core.param_sets import ControllerParams
from orthosis_ntsm.core.params import check_live_change
from orthosis_ntsm.core.params import CONTROLLER_SPECS
from orthosis_ntsm.core.stamped import time_ns
from orthosis_ntsm.core.topics import CONTROLLER_NODE
from orthosis_ntsm.core.topics import CONTROLLER_STATE
from orthosis_ntsm.core.topics import CURRENT_COMMAND
from orthosis_ntsm.core.topics import ESTOP
from orthosis_ntsm.core.topics import JOINT_STATES
from orthosis_ntsm.core.topics import REFERENCE
from orthosis_ntsm.core.watchdog import PUBLISHER_CHECK_PERIOD
from orthosis_ntsm.errors import OrthosisError
from orthosis_ntsm.ros import lifecycle
from orthosis_ntsm.ros import node_main as ros_node_main
from orthosis_ntsm.ros import param_gate
from orthosis_ntsm.ros.controller_lifecycle import ControllerLifecycle
from orthosis_ntsm.ros.controller_watchdogs import ControllerWatchdogs
from orthosis_ntsm.ros.diagnostics import DIAGNOSTICS
from orthosis_ntsm.ros.diagnostics import diagnostics_timer
from orthosis_ntsm.ros.diagnostics import log_lines
from orthosis_ntsm.ros.diagnostics import status_array
from orthosis_ntsm.ros.drain import create_draining_subscription
from orthosis_ntsm.ros.drain import drain
from orthosis_ntsm.ros.interfaces import command_type
from orthosis_ntsm.ros.qos import DATA_QOS
from orthosis_ntsm.ros.qos import LOCKSTEP_DATA_QOS
from orthosis_ntsm.ros.qos import overridable
from orthosis_ntsm.ros.qos import own
from orthosis_ntsm.ros.ticker import ClockTicker
from orthosis_ntsm.ros.ticker import StampTicker
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.lifecycle import LifecycleNode
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool
from trajectory_msgs.msg import JointTrajectory

ENABLE_SERVICE = '~/enable'


class ControllerNode(ControllerLifecycle, ControllerWatchdogs, LifecycleNode):
    """Run the control law at ``rate_hz`` and publish the safe current command."""

    def __init__(self, node_name: str = CONTROLLER_NODE, **kwargs) -> None:
        """Declare and check the parameters; with ``autostart`` configure at once."""
        super().__init__(node_name, **kwargs)
        params = param_gate.declare_params(self, ControllerParams)
        self._lockstep = bool(self.get_parameter('use_sim_time').value)
        self._loop: ControlLoop | None = None
        self._retired: ControlLoop | None = None   # the loop before cleanup: its latch stays
        self._changed: set[str] = set()
        self._gate = param_gate.ParameterGate(self, ControllerParams, self._check,
                                              self._changed.update)
        # The hot path is serialized: joint_states decoded by a cached layout, current_command
        # and controller_state (one labelled dimension per field) encoded into CDR bytes.
        self._state_encoder = Float64ArrayEncoder(STATE_FIELDS, len(STATE_FIELDS))
        self._state_decoder = JointStateDecoder()
        self._interfaces = lifecycle.Interfaces(self)
        self._ticker = self._zero_timer = None
        self._held_ns: int | None = None   # lock-step: the tick that came while inactive
        self._active = False               # the lifecycle's active (activating included)
        self.configure_error: OrthosisError | None = None
        self._activate_message = ''
        lifecycle.begin(self, params.autostart)

    # -- interfaces (created by configure, ros/controller_lifecycle.py) --------------

    def _create_interfaces(self, params: ControllerParams) -> None:
        # DATA_QOS everywhere: a command is never dropped silently nor handed stale to a
        # late joiner, and the inputs match the simulator's and the trajectory's writers.
        # The command and the two inputs take QoS overrides (ros/qos.overridable).
        output_qos = LOCKSTEP_DATA_QOS if self._lockstep else DATA_QOS
        self._codec = CommandCodec(CommandForm.of(params))   # current_command, serialized
        self._command_pub = self.create_publisher(
            command_type(self._codec.form), CURRENT_COMMAND, own(output_qos),
            qos_overriding_options=overridable())
        self._state_pub = self.create_publisher(Float64MultiArray, CONTROLLER_STATE, output_qos)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self._state_sub = create_draining_subscription(
            self, JointState, JOINT_STATES, self._on_joint_state, own(DATA_QOS), raw=True,
            qos_overriding_options=overridable())
        self._reference_sub = create_draining_subscription(
            self, JointTrajectory, REFERENCE, self._on_reference, own(DATA_QOS),
            qos_overriding_options=overridable())
        self._estop_sub = create_draining_subscription(self, Bool, ESTOP, self._on_estop, DATA_QOS)
        self.create_service(SetBool, ENABLE_SERVICE, self._on_enable)
        ticker = StampTicker if params.tick_source == 'joint_states' else ClockTicker
        self._ticker = ticker(self, 1.0 / params.rate_hz, self._on_timer, params.tick_offset,
                              params.tick_spin, poll=self._take_inputs)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._schedule = DiagnosticsSchedule(self._lockstep)
        self._diagnostics_timer = diagnostics_timer(
            self, params.diagnostics_rate_hz, self._on_diagnostics, self._steady)
        self._stall = StallZeroOutput()
        self._stall_timer = self.create_timer(
            STALL_CHECK_PERIOD, self._on_stall_check, clock=self._steady)
        self.create_timer(PUBLISHER_CHECK_PERIOD, self._check_publishers, clock=self._steady)

    # -- accessors (tests, diagnostics) ------------------------------------------------

    loop = property(lambda self: self._loop,
                    doc='The core loop: its controller, counters, pending ticks, watchdog.')
    supervisor = property(lambda self: self._loop.supervisor,
                          doc='The safety supervisor in force.')
    params = property(lambda self: self._loop.params if self._loop is not None else
                      param_gate.read_params(self, ControllerParams),
                      doc='The parameter object in force.')
    lifecycle_state = property(lambda self: lifecycle.state_label(self),
                               doc="'unconfigured', 'inactive', 'active' or 'finalized'.")

    # -- parameters --------------------------------------------------------------------

    def _check(self, proposed: ControllerParams) -> None:
        """Raise naming the fault unless ``proposed`` may replace the set in force now."""
        if self._loop is not None:
            check_live_change(self._loop.params, proposed, self._loop.enabled)

    def _apply_changes(self) -> None:
        """Take the parameter changes since the last tick into account."""
        changed = set(self._changed)
        self._changed.clear()
        params = param_gate.read_params(self, ControllerParams)
        previous = self._loop.apply(params)
        self._ticker.set_timing(1.0 / params.rate_hz, params.tick_offset, params.tick_spin)
        if params.rate_hz != previous.rate_hz and self._zero_timer is not None:
            self._start_zero_timer()
        if params.diagnostics_rate_hz != previous.diagnostics_rate_hz:
            self._diagnostics_timer = diagnostics_timer(
                self, params.diagnostics_rate_hz, self._on_diagnostics, self._steady,
                replaces=self._diagnostics_timer)
        self.get_logger().info('parameters applied: ' + ', '.join(
            f'{name}={params.value(name)!r}' for name in sorted(changed)))

    # -- inputs ------------------------------------------------------------------------

    def _clock_ns(self) -> int:
        # Off sim time the node's clock is the system clock: time.time_ns, no Time object.
        return self.get_clock().now().nanoseconds if self._lockstep else time.time_ns()

    def _on_joint_state(self, data: bytes) -> None:
        decoded = self._state_decoder.decode(data)
        if decoded is None:   # a layout the decoder does not know: rclpy decodes it
            msg = deserialize_message(data, JointState)
            decoded = (msg.name, msg.position, msg.velocity, msg.effort,
                       time_ns(msg.header.stamp))
        self._loop.on_joint_state(*decoded, self._clock_ns(), time.monotonic())
        self._log_events()
        if self._lockstep:   # only lock-step has pending ticks
            self._try_complete()
            if isinstance(self._ticker, StampTicker):
                self._ticker.saw(decoded[-1])   # tick_source joint_states: the state is the tick

    def _on_reference(self, msg: JointTrajectory) -> None:
        warning = self._loop.on_reference(msg, self._clock_ns())
        if warning is not None:
            self.get_logger().warning(warning)
        self._log_events()
        self._try_complete()

    def _on_estop(self, msg: Bool) -> None:
        self.supervisor.set_estop(bool(msg.data), self._loop.now(self._clock_ns()))
        self._log_events()

    def _on_enable(self, request: SetBool.Request,
                   response: SetBool.Response) -> SetBool.Response:
        # The operator's button: on an inactive node, true asks for the lifecycle activate
        # first; a FAULT still latched after it is then cleared as by ~/enable on an active one.
        if request.data and lifecycle.state_label(self) == 'inactive':
            response.success = self.trigger_activate() is lifecycle.SUCCESS
            response.message = self._activate_message
            if not response.success or self._loop.enabled:
                return response
        response.success, response.message = self.supervisor.enable(
            bool(request.data), self._loop.now(self._clock_ns()))
        self._log_events()
        return response

    # -- ticks -------------------------------------------------------------------------

    def _on_timer(self) -> None:
        if self._changed:
            self._apply_changes()
        if not self._loop.commanding:    # inactive: no command (lock-step: run at activate)
            self._held_ns = self._clock_ns() if self._lockstep else None
            return
        # Inputs delivered but not yet dispatched go first (after a pause of this process the
        # newest joint state is judged, not one from before it); the tick's time is read after
        # them, so no state taken now is newer than the tick that judges it.
        self._take_inputs()
        t_ns = self._clock_ns()
        # The ticker ignores a /clock value published again, but fires on any jump back; a
        # jump back into ticks already handled (a stale /clock, not a restart from time_origin)
        # gives no second command: one command per period, always.
        if self._loop.tick(t_ns, time.monotonic()) is TickDecision.RUN:
            self._complete(t_ns)

    def _take_inputs(self) -> None:
        """Handle the e-stop, joint states and references delivered, not yet dispatched."""
        drain(self._estop_sub, self._on_estop)
        drain(self._state_sub, self._on_joint_state)
        drain(self._reference_sub, self._on_reference)

    def _try_complete(self) -> None:
        t_ns = self._loop.take_ready()
        if t_ns is not None:
            self._complete(t_ns)

    def _complete(self, t_ns: int) -> None:
        """Run one control step for the tick at ``t_ns`` and publish its outputs."""
        wall = time.monotonic()
        tick = self._loop.complete(t_ns, wall)
        self._command_pub.publish(self._codec.encode(tick.u))
        self._state_pub.publish(self._state_encoder.encode(tick.row(self._clock_ns() / 1e9)))
        self._log_events()
        if self._schedule.due or self._loop.outlet.owed(wall):
            self._publish_diagnostics()

    # -- diagnostics and logging -------------------------------------------------------

    def _on_diagnostics(self) -> None:
        t_ns = self._loop.take_overdue(time.monotonic())
        if t_ns is not None:
            self.get_logger().warning(overdue_line(t_ns))
            self._complete(t_ns)
        if self._schedule.on_timer():   # else the next tick sends them after its command
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        self._schedule.published()
        self._diagnostics_pub.publish(self.diagnostics_message())

    def diagnostics_message(self) -> DiagnosticArray:
        """Return the DiagnosticArray of the safety layer and the control loop."""
        level, message, values = self._loop.diagnostics(self._loop.now(self._clock_ns()),
                                                        time.monotonic())
        return status_array(self, 'safety', level, message, self.params.joint_name, values)

    def _log_events(self) -> None:
        """Log the new safety events and publish the diagnostics, both rate-limited."""
        lines, send = self._loop.take_events(time.monotonic())
        if lines:
            log_lines(self.get_logger(), lines)
        if self.supervisor.active and not self._active:
            self.trigger_activate()     # autostart: the supervisor enabled itself
        if send:
            self._publish_diagnostics()


main = ros_node_main.entry_point(
    CONTROLLER_NODE,
    'NTSM (or P/PI/PD/PID) current controller of the knee orthosis: subscribes joint_states, '
    'reference and estop, publishes current_command, controller_state and /diagnostics; '
    'service ~/enable; a lifecycle node (~/change_state, ~/get_state).',
    CONTROLLER_SPECS, ControllerNode, on_exit=lifecycle.finalize)
"""Run the node until Ctrl-C, SIGTERM or an external shutdown."""

if __name__ == '__main__':
    main()
