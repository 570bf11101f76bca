# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The ``ntsm_controller`` node: a thin ROS shell around the core controller and safety layer.

On every tick of a timer on the node's clock (``rate_hz``; sim time works) it takes the
joint state of ``joint_name`` and the reference, runs
:class:`orthosis_ntsm.core.controllers.Controller` (position filter, velocity, law), passes the
command through :class:`orthosis_ntsm.core.safety.SafetySupervisor` and publishes
``current_command`` and ``controller_state``. With ``use_sim_time`` it follows the
lock-step pending-tick rule of doc/lockstep.md, so a lock-step run is bit-identical
whatever order /clock, joint_states and reference arrive in; in real time a tick never
waits, and its time on the wall clock is set by ``tick_offset`` and ``tick_spin``
(:mod:`orthosis_ntsm.ros.ticker`). Parameter changes are validated by the core and take
effect at the next tick.

A second watchdog runs on the steady (wall) clock, so it works when sim time stops: if
neither a valid joint state nor a tick came for ``stall_timeout`` wall seconds (the
simulator died in lock-step, so /clock stopped and the ticks with it), it latches FAULT
(``state_stalled``) and publishes 0.0 A on ``current_command`` at the control rate on the
steady clock until the output is re-enabled. In real time the ticks go on and the
supervisor's own ``state_timeout`` watchdog covers data loss.
"""

from __future__ import annotations

import math
import time
from typing import Mapping, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_msgs.msg import Float64
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import MultiArrayDimension
from std_msgs.msg import MultiArrayLayout
from std_srvs.srv import SetBool
from trajectory_msgs.msg import JointTrajectory

from orthosis_ntsm.ros import node_main as ros_node_main
from orthosis_ntsm.ros import params as ros_params
from orthosis_ntsm.ros.diagnostics import DIAGNOSTICS
from orthosis_ntsm.ros.diagnostics import diagnostics_timer
from orthosis_ntsm.ros.diagnostics import status_array
from orthosis_ntsm.ros.drain import create_draining_subscription
from orthosis_ntsm.ros.drain import drain
from orthosis_ntsm.ros.qos import DATA_QOS
from orthosis_ntsm.ros.qos import LOCKSTEP_DATA_QOS
from orthosis_ntsm.ros.ticker import check_tick_timing
from orthosis_ntsm.ros.ticker import ClockTicker
from orthosis_ntsm.core.controllers import Controller
from orthosis_ntsm.core.controllers import gain_names
from orthosis_ntsm.errors import ParameterError
from orthosis_ntsm.core.law import LawOutput
from orthosis_ntsm.core.node_params import CONTROLLER_SPECS
from orthosis_ntsm.core.params import CONTROLLER_PARAMS
from orthosis_ntsm.core.params import NTSM_PARAMS
from orthosis_ntsm.core.params import PID_PARAMS
from orthosis_ntsm.core.params import Value
from orthosis_ntsm.core.safety import check_safety_params
from orthosis_ntsm.core.safety_params import check_live_change
from orthosis_ntsm.core.safety import JointSample
from orthosis_ntsm.core.safety import Reason
from orthosis_ntsm.core.safety import SAFETY_PARAMS
from orthosis_ntsm.core.safety import SafetyState
from orthosis_ntsm.core.safety import SafetySupervisor
from orthosis_ntsm.core.safety import STATE_STALLED
from orthosis_ntsm.core.safety import TickStats
from orthosis_ntsm.core.stamped import Setpoint
from orthosis_ntsm.core.stamped import StampBuffer
from orthosis_ntsm.core.topics import CONTROLLER_NODE
from orthosis_ntsm.core.topics import CONTROLLER_STATE
from orthosis_ntsm.core.topics import CURRENT_COMMAND
from orthosis_ntsm.core.topics import ESTOP
from orthosis_ntsm.core.topics import JOINT_STATES
from orthosis_ntsm.core.topics import REFERENCE

ENABLE_SERVICE = '~/enable'

STALL_CHECK_PERIOD = 0.005
"""Period of the steady-clock stall check [s] (200 Hz, whatever the control rate)."""

GAINS = tuple(spec.name for spec in NTSM_PARAMS + PID_PARAMS)
SETTINGS = tuple(spec.name for spec in CONTROLLER_PARAMS)
SAFETY = tuple(spec.name for spec in SAFETY_PARAMS)

STATE_FIELDS: tuple[str, ...] = (
    'e', 'e_dot', 's', 'p', 'u_raw', 'u', 'saturated', 'state', 'theta', 'theta_dot',
    'theta_d', 'theta_d_dot', 'theta_d_ddot', 'u_law', 'tick_time', 'state_age')
"""
Labels of controller_state, in order: e [rad], e_dot [rad/s], s [rad], p [rad/s^2],
u_raw [A] (law before the current limit), u [A] (sent), saturated (0/1), state (code of
STATE_CODES), theta [rad] (filtered), theta_dot [rad/s] (used by the law), theta_d [rad],
theta_d_dot [rad/s], theta_d_ddot [rad/s^2], u_law [A] (law after the limit, before the
safety gate), tick_time [s] (node clock), state_age [s] (node clock when current_command
went out minus the stamp of the joint state the law used: the joint_states ->
current_command latency; NaN without a state)."""

STATE_CODES: dict[SafetyState, float] = {
    SafetyState.DISABLED: 0.0, SafetyState.ENABLED: 1.0,
    SafetyState.FAULT: 2.0, SafetyState.ESTOP: 3.0}
"""Numeric code of the safety state in controller_state."""

COMMAND_QOS = DATA_QOS
"""
current_command and controller_state: reliable, keep last 100, volatile. A command must
not be dropped silently (lock-step advances one period per command) and a late joiner must
not get a stale one, so neither sensor-data (best effort) nor transient-local QoS."""

INPUT_QOS = DATA_QOS
"""
joint_states, reference, estop: reliable, keep last 100, volatile (matches the simulator
and the trajectory publisher; a best-effort publisher does not match a reliable reader)."""

PENDING_TIMEOUT = 1.0
"""Wall seconds after which a pending lock-step tick completes with the data at hand."""

REFERENCE_HOLD_AFTER = 0.1
"""Real time: a reference older than this [s] is held (theta_d fixed, derivatives 0)."""


def stamp_ns(stamp) -> int:
    """Return a builtin_interfaces/Time as integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def gains_of(values: Mapping[str, Value]) -> dict[str, float]:
    """Return the gains of the law named in ``values``."""
    return {name: float(values[name]) for name in gain_names(str(values['law']))}


def make_controller(values: Mapping[str, Value]) -> Controller:
    """Return the core controller for a parameter set; raises naming the fault."""
    settings = {name: values[name] for name in SETTINGS}
    return Controller(str(values['law']), gains_of(values), settings,
                      1.0 / float(values['rate_hz']))


def state_layout() -> MultiArrayLayout:
    """Return the controller_state layout: one labelled dimension per field."""
    return MultiArrayLayout(
        dim=[MultiArrayDimension(label=name, size=1, stride=1) for name in STATE_FIELDS],
        data_offset=0)


class ControllerNode(Node):
    """Run the control law at ``rate_hz`` and publish the safe current command."""

    def __init__(self, node_name: str = CONTROLLER_NODE, **kwargs) -> None:
        """Declare and check the parameters, build the core objects, wire the topics."""
        super().__init__(node_name, **kwargs)
        values = ros_params.declare(self, CONTROLLER_SPECS)
        self._check(values, startup=True)
        self._values = values
        self._lockstep = bool(self.get_parameter('use_sim_time').value)
        self._controller = make_controller(values)
        self._supervisor = SafetySupervisor(
            {name: values[name] for name in SAFETY}, joint=str(values['joint_name']),
            current_limit=float(values['current_limit']),
            period=1.0 / float(values['rate_hz']))
        self._changed: set[str] = set()
        self._gate = ros_params.ParameterGate(self, CONTROLLER_SPECS, self._check,
                                              self._changed.update)

        self._states = StampBuffer()
        self._references = StampBuffer()
        self._state_seen_ns: int | None = None
        self._reference_seen_ns: int | None = None
        self._pending_ns: int | None = None
        self._pending_since = 0.0
        self._last_tick_ns: int | None = None
        self._layout = state_layout()
        self.counters = dict.fromkeys(
            ('ticks', 'repeated_ticks', 'pending_ticks', 'pending_timeouts', 'pending_abandoned',
             'reference_malformed', 'reference_held', 'stall_zero_commands'), 0)
        """Node-level counters, published in the diagnostics."""
        self.answer_max = 0.0
        """Longest wall time [s] from a command to the joint state after it."""
        self.last_output: LawOutput | None = None
        """Law output of the last completed tick (None when it had no data)."""

        output_qos = LOCKSTEP_DATA_QOS if self._lockstep else COMMAND_QOS
        self._command_pub = self.create_publisher(Float64, CURRENT_COMMAND, output_qos)
        self._state_pub = self.create_publisher(
            Float64MultiArray, CONTROLLER_STATE, output_qos)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self._state_sub = create_draining_subscription(
            self, JointState, JOINT_STATES, self._on_joint_state, INPUT_QOS)
        self._reference_sub = create_draining_subscription(
            self, JointTrajectory, REFERENCE, self._on_reference, INPUT_QOS)
        create_draining_subscription(self, Bool, ESTOP, self._on_estop, INPUT_QOS)
        self.create_service(SetBool, ENABLE_SERVICE, self._on_enable)
        self._ticker = ClockTicker(self, 1.0 / float(values['rate_hz']), self._on_timer,
                                   float(values['tick_offset']), float(values['tick_spin']),
                                   poll=self._take_inputs)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diagnostics_due = False
        self._diagnostics_timer = diagnostics_timer(
            self, values['diagnostics_rate_hz'], self._on_diagnostics, self._steady)
        self._state_wall: float | None = None     # monotonic time of the last valid state
        self._tick_wall = time.monotonic()        # monotonic time of the last tick
        self._check_wall = time.monotonic()       # monotonic time of the last stall check
        self._stall_latched = False
        self._strikes = 0
        self._zero_timer = None
        self._stall_timer = self.create_timer(
            STALL_CHECK_PERIOD, self._on_stall_check, clock=self._steady)
        clock = 'lock-step (sim time)' if self._lockstep else 'real time'
        autostart = ' (autostart on the first valid joint state)' if values['autostart'] else ''
        self.get_logger().info(
            f"law {values['law']} at {values['rate_hz']:g} Hz on joint "
            f"{values['joint_name']!r}, {clock}, output {self._supervisor.state.value}"
            + autostart)

    # -- accessors (tests, diagnostics) ------------------------------------------------

    @property
    def supervisor(self) -> SafetySupervisor:
        """Return the safety supervisor in force."""
        return self._supervisor

    @property
    def controller(self) -> Controller:
        """Return the core controller in force."""
        return self._controller

    @property
    def last_state_stamp_ns(self) -> int | None:
        """Return the newest stamp [ns] of a joint state for our joint (valid or not)."""
        return self._state_seen_ns

    @property
    def last_reference_stamp_ns(self) -> int | None:
        """Return the newest stamp [ns] of a well-formed reference (accepted or not)."""
        return self._reference_seen_ns

    @property
    def pending_tick_ns(self) -> int | None:
        """Return the time [ns] of the tick waiting for data, or None."""
        return self._pending_ns

    # -- parameters --------------------------------------------------------------------

    def _check(self, values: Mapping[str, Value], startup: bool = False) -> None:
        """Raise naming the fault unless ``values`` is a consistent parameter set."""
        make_controller(values)
        check_safety_params(values)
        check_tick_timing(1.0 / float(values['rate_hz']), float(values['tick_offset']),
                          float(values['tick_spin']))
        if not str(values['joint_name']):
            raise ParameterError("parameter 'joint_name' must not be empty")
        if startup:
            return
        check_live_change(self._values, values,
                          self._supervisor.state is SafetyState.ENABLED)

    def _apply_changes(self) -> None:
        """Take the parameter changes since the last tick into account."""
        changed = set(self._changed)
        self._changed.clear()
        values = ros_params.read(self, CONTROLLER_SPECS)
        previous, self._values = self._values, values
        rebuild = {'law', 'rate_hz', 'current_limit', 'filter_cutoff_hz', 'velocity_estimator',
                   'velocity_cutoff_hz', 'levant_lipschitz', 'observer_bandwidth_hz',
                   'observer_input_gain'}
        if changed & rebuild:
            self._controller = make_controller(values)
        else:
            if changed & set(GAINS):
                self._controller.law.set_gains(gains_of(values))
            self._controller.estimate_velocity = bool(values['estimate_velocity'])
        safety = {name: values[name] for name in changed & set(SAFETY)}
        if safety:
            self._supervisor.set_params(safety)
        self._supervisor.current_limit = float(values['current_limit'])
        if values['joint_name'] != previous['joint_name']:
            self._supervisor.joint = str(values['joint_name'])
            self._states.clear()
            self._state_seen_ns = None
        period = 1.0 / float(values['rate_hz'])
        self._ticker.set_timing(period, float(values['tick_offset']),
                                float(values['tick_spin']))
        if values['rate_hz'] != previous['rate_hz']:
            self._supervisor.stats = TickStats(period)
            if self._zero_timer is not None:
                self.destroy_timer(self._zero_timer)
                self._zero_timer = self.create_timer(period, self._on_zero_timer,
                                                     clock=self._steady)
        if values['diagnostics_rate_hz'] != previous['diagnostics_rate_hz']:
            self._diagnostics_timer = diagnostics_timer(
                self, values['diagnostics_rate_hz'], self._on_diagnostics, self._steady,
                replaces=self._diagnostics_timer)
        self.get_logger().info('parameters applied: ' + ', '.join(
            f'{name}={values[name]!r}' for name in sorted(changed)))

    # -- inputs ------------------------------------------------------------------------

    def _now(self, stamp_ns: int | None = None) -> float:
        """
        Return the time [s] to give the supervisor for an event outside a tick.

        Real time: the node's clock. Lock-step: never earlier than the newest joint-state
        stamp, because the simulator publishes joint_states(t) before /clock(t) and a
        state judged at the previous clock value would look older than it is.
        """
        now_ns = self.get_clock().now().nanoseconds
        if self._lockstep:
            for candidate in (stamp_ns, self._state_seen_ns):
                if candidate is not None and candidate > now_ns:
                    now_ns = candidate
        return now_ns / 1e9

    def _on_joint_state(self, msg: JointState) -> None:
        t_ns = stamp_ns(msg.header.stamp)
        result = self._supervisor.on_joint_state(
            msg.name, msg.position, msg.velocity, msg.effort, t_ns / 1e9, self._now(t_ns))
        if isinstance(result, JointSample):
            self._states.add(t_ns, result)
            wall = time.monotonic()
            if self._state_wall is not None and self._state_wall < self._tick_wall:
                wait = wall - self._tick_wall
                if wait > self.answer_max:
                    self.answer_max = wait
            self._state_wall = wall
        elif result.reason == Reason.STAMP_BACKWARDS:
            self._states.clear()
        if isinstance(result, JointSample) or result.reason != Reason.MISSING_JOINT:
            # Any message for our joint, accepted or not, completes a pending tick: a bad
            # one faults the output instead of stalling the lock-step loop.
            restarted = not isinstance(result, JointSample) \
                and result.reason == Reason.STAMP_BACKWARDS
            if restarted or self._state_seen_ns is None or t_ns > self._state_seen_ns:
                self._state_seen_ns = t_ns
        self._log_events()
        self._try_complete()

    def _on_reference(self, msg: JointTrajectory) -> None:
        joint = str(self._values['joint_name'])
        setpoint = self._setpoint(msg, joint)
        if setpoint is None:
            self.counters['reference_malformed'] += 1
            why = (f'reference ignored: needs one point with a position for {joint!r} '
                   f'(joint_names {list(msg.joint_names)})')
            self._supervisor.on_malformed_reference(why)
            if self.counters['reference_malformed'] == 1:
                self.get_logger().warning(why + '; further ones are only counted')
            return
        refusal = self._supervisor.on_reference(
            setpoint.theta_d, setpoint.theta_d_dot, setpoint.theta_d_ddot,
            setpoint.stamp_ns / 1e9, self._now())
        if refusal is None:
            self._references.add(setpoint.stamp_ns, setpoint)
        elif refusal.reason in Reason.REFERENCE_UNUSED:
            self._log_stamp_refusal(refusal)
            return  # not used, and no tick waits on it
        if self._reference_seen_ns is None or setpoint.stamp_ns > self._reference_seen_ns:
            self._reference_seen_ns = setpoint.stamp_ns
        self._log_events()
        self._try_complete()

    def _log_stamp_refusal(self, refusal) -> None:
        """Log the first reference refused for its stamp; the rest are counted."""
        count = self._supervisor.counts()['rejected'][refusal.reason]
        if count == 1:
            self.get_logger().warning(f'reference refused ({refusal.reason}): '
                                      f'{refusal.message}; further ones are only counted')

    @staticmethod
    def _setpoint(msg: JointTrajectory, joint: str) -> Setpoint | None:
        """Return the first point's setpoint for ``joint``, or None if malformed."""
        if not msg.points or joint not in msg.joint_names:
            return None
        index = list(msg.joint_names).index(joint)
        point = msg.points[0]
        count = len(msg.joint_names)
        if len(point.positions) != count or len(point.velocities) not in (0, count) \
                or len(point.accelerations) not in (0, count):
            return None
        velocity = point.velocities[index] if len(point.velocities) else 0.0
        acceleration = point.accelerations[index] if len(point.accelerations) else 0.0
        t_ns = stamp_ns(msg.header.stamp) + (point.time_from_start.sec * 1_000_000_000
                                             + point.time_from_start.nanosec)
        return Setpoint(t_ns, float(point.positions[index]), float(velocity),
                        float(acceleration))

    def _on_estop(self, msg: Bool) -> None:
        self._supervisor.set_estop(bool(msg.data), self._now())
        self._log_events()

    def _on_enable(self, request: SetBool.Request,
                   response: SetBool.Response) -> SetBool.Response:
        response.success, response.message = self._supervisor.enable(
            bool(request.data), self._now())
        self._log_events()
        return response

    # -- ticks -------------------------------------------------------------------------

    def _on_timer(self) -> None:
        t_ns = self.get_clock().now().nanoseconds
        if self._changed:
            self._apply_changes()
        # Inputs already delivered but not yet dispatched go first: after this process was
        # itself busy (a long callback, the scheduler) the newest joint state is judged,
        # not the one from before the pause, which would look stale.
        self._take_inputs()
        if self._lockstep and (t_ns == self._pending_ns or self._repeated(t_ns)):
            # The ticker ignores a /clock value published again, but fires on any jump
            # back; a jump back into ticks already handled (a stale /clock, not a restart
            # from time_origin) gives no second command: one command per period, always.
            self.counters['repeated_ticks'] += 1
            return
        if self._pending_ns is not None:
            self.counters['pending_abandoned'] += 1
            self._pending_ns = None
        if self._lockstep and not self._ready(t_ns):
            self._pending_ns = t_ns
            self._pending_since = time.monotonic()
            self.counters['pending_ticks'] += 1
            return
        self._complete(t_ns)

    def _take_inputs(self) -> None:
        """Handle the joint states and references delivered but not yet dispatched."""
        drain(self._state_sub, self._on_joint_state)
        drain(self._reference_sub, self._on_reference)

    def _repeated(self, t_ns: int) -> bool:
        """Return True when ``t_ns`` is a tick already handled (not a restarted sim time)."""
        last = self._last_tick_ns
        return last is not None and last - 2 * round(1e9 * self._controller.dt) <= t_ns <= last

    def _ready(self, t_ns: int) -> bool:
        """Return True when a joint state and a reference stamped >= ``t_ns`` arrived."""
        return (self._state_seen_ns is not None and self._state_seen_ns >= t_ns
                and self._reference_seen_ns is not None and self._reference_seen_ns >= t_ns)

    def _try_complete(self) -> None:
        if self._pending_ns is not None and self._ready(self._pending_ns):
            t_ns, self._pending_ns = self._pending_ns, None
            self._complete(t_ns)

    def _complete(self, t_ns: int) -> None:
        """Run one control step for the tick at ``t_ns`` and publish its outputs."""
        now = t_ns / 1e9
        nominal = self._controller.dt
        dt = nominal if self._last_tick_ns is None else (t_ns - self._last_tick_ns) / 1e9
        self._last_tick_ns = t_ns
        self._tick_wall = time.monotonic()
        if self._lockstep:
            sample = self._states.at_or_before(t_ns)
            setpoint = self._references.at_or_before(t_ns)
        else:
            sample = self._states.newest()
            setpoint = self._references.newest()
        output = None
        u_law = 0.0
        theta_d = theta_d_dot = theta_d_ddot = math.nan
        guard_sample = sample
        if sample is not None and setpoint is not None:
            if not self._lockstep and abs(t_ns - setpoint.stamp_ns) > REFERENCE_HOLD_AFTER * 1e9:
                self.counters['reference_held'] += 1
                theta_d, theta_d_dot, theta_d_ddot = setpoint.theta_d, 0.0, 0.0
            else:
                theta_d, theta_d_dot, theta_d_ddot = setpoint.at(t_ns)
            output = self._controller.step(sample.position, sample.velocity, theta_d,
                                           theta_d_dot, theta_d_ddot, dt)
            u_law = output.u
            if output.valid:
                guard_sample = sample.with_velocity(theta_d_dot - output.e_dot)
        u, state = self._supervisor.gate(u_law, now, guard_sample)
        self._controller.applied_current = u
        if state is not SafetyState.ENABLED:
            self._controller.law.reset()
        self.last_output = output
        self.counters['ticks'] += 1
        self._command_pub.publish(Float64(data=u))
        state_age = (self.get_clock().now().nanoseconds / 1e9 - sample.stamp
                     if output is not None else math.nan)
        self._state_pub.publish(self._state_message(output, u, u_law, state, theta_d,
                                                    theta_d_dot, theta_d_ddot, now, state_age))
        self._log_events()
        if self._diagnostics_due:
            self._publish_diagnostics()

    def _state_message(self, out: LawOutput | None, u: float, u_law: float,
                       state: SafetyState, theta_d: float, theta_d_dot: float,
                       theta_d_ddot: float, now: float, state_age: float,
                       ) -> Float64MultiArray:
        nan = math.nan
        if out is None:
            e = e_dot = s = p = u_raw = theta = theta_dot = nan
            saturated = 0.0
        else:
            e, e_dot, s, p, u_raw = out.e, out.e_dot, out.s, out.p, out.u_raw
            saturated = 1.0 if out.saturated else 0.0
            theta, theta_dot = theta_d - e, theta_d_dot - e_dot
        msg = Float64MultiArray(layout=self._layout)
        msg.data = [e, e_dot, s, p, u_raw, u, saturated, STATE_CODES[state], theta, theta_dot,
                    theta_d, theta_d_dot, theta_d_ddot, u_law, now, state_age]
        return msg

    # -- steady-clock stall watchdog ---------------------------------------------------

    @property
    def stalled(self) -> bool:
        """Return True while the stall watchdog holds the output at 0 A."""
        return self._stall_latched

    def _on_stall_check(self) -> None:
        """
        Latch FAULT when neither a valid joint state nor a tick came for ``stall_timeout``.

        Wall time. A tick pending for its reference (the joint state for it is in) is not
        judged: the simulator did answer, and in lock-step nothing moves meanwhile. In real
        time the ticks go on, so this never fires there; ``state_timeout`` covers it.
        """
        now = time.monotonic()
        gap, self._check_wall = now - self._check_wall, now
        timeout = float(self._values['stall_timeout'])
        if self._state_wall is None or gap > max(3.0 * STALL_CHECK_PERIOD, 0.5 * timeout):
            return  # no data yet, or this process itself was paused: cannot judge
        if self._pending_ns is not None and self._state_seen_ns is not None \
                and self._state_seen_ns >= self._pending_ns:
            self._strikes = 0
            return  # the simulator answered; the pending tick waits for its reference
        quiet = now - max(self._state_wall, self._tick_wall)
        if quiet <= timeout or self._supervisor.state is not SafetyState.ENABLED:
            self._strikes = 0
            return
        self._strikes += 1
        if self._strikes < 2:
            return  # once more, after the executor has taken any message already waiting
        if not self._supervisor.trip(
                STATE_STALLED, f'no joint state for {quiet:.4f} s of wall time after the '
                               f'last command (stall_timeout {timeout:g} s)'):
            return
        self._stall_latched = True
        self._controller.law.reset()
        self._publish_zero()
        self._log_events()
        if self._zero_timer is None:
            self._zero_timer = self.create_timer(
                1.0 / float(self._values['rate_hz']), self._on_zero_timer, clock=self._steady)

    def _on_zero_timer(self) -> None:
        """After a stall: 0 A at the control rate while the ticks are silent."""
        if self._supervisor.state is SafetyState.ENABLED:
            self._stall_latched = False
            self.destroy_timer(self._zero_timer)
            self._zero_timer = None
            return
        period = 1.0 / float(self._values['rate_hz'])
        if time.monotonic() - self._tick_wall > 1.5 * period:
            self._publish_zero()

    def _publish_zero(self) -> None:
        self.counters['stall_zero_commands'] += 1
        self._command_pub.publish(Float64(data=0.0))

    # -- diagnostics and logging -------------------------------------------------------

    def _on_diagnostics(self) -> None:
        if self._pending_ns is not None and \
                time.monotonic() - self._pending_since > PENDING_TIMEOUT:
            t_ns, self._pending_ns = self._pending_ns, None
            self.counters['pending_timeouts'] += 1
            self.get_logger().warning(
                f'tick at {t_ns / 1e9:.6f} s waited {PENDING_TIMEOUT:g} s for '
                'joint_states/reference; completing it with the data at hand')
            self._complete(t_ns)
        if self._lockstep or self._diagnostics_due:
            self._publish_diagnostics()
        else:
            # On the wall clock the next tick sends them right after its command, in the
            # slack before the tick after: run from this timer's own phase, their ~0.2 ms
            # made a tick more than a period late in about a third of their calls.
            # Due twice without a tick in between, they go out from here.
            self._diagnostics_due = True

    def _publish_diagnostics(self) -> None:
        self._diagnostics_due = False
        self._diagnostics_pub.publish(self.diagnostics_message())

    def diagnostics_message(self) -> DiagnosticArray:
        """Return the DiagnosticArray of the safety layer and the control loop."""
        report = self._supervisor.diagnostics(self._now())
        values = list(report.values) + list(self.counters.items()) + [
            ('law', self._values['law']), ('rate_hz', f"{self._values['rate_hz']:g}"),
            ('joint_name', self._values['joint_name']),
            ('clock', 'sim time' if self._lockstep else 'system'),
            ('answer_max_ms', f'{self.answer_max * 1e3:.3f}'),
            ('stall_timeout_s', f"{self._values['stall_timeout']:g}")]
        return status_array(self, 'safety', report.level, report.message,
                            str(self._values['joint_name']), values)

    def _log_events(self) -> None:
        """Log each new safety event once; publish the diagnostics at once after any."""
        logger = self.get_logger()
        event = self._supervisor.pop_event()
        if event is None:
            return
        while event is not None:
            if event.level >= 2:
                logger.error(event.message)
            elif event.level == 1:
                logger.warning(event.message)
            else:
                logger.info(event.message)
            event = self._supervisor.pop_event()
        self._publish_diagnostics()


parse_args = ros_node_main.node_options(
    CONTROLLER_NODE,
    'NTSM (or P/PI/PD/PID) current controller of the knee orthosis: '
    'subscribes joint_states, reference and estop, publishes '
    'current_command, controller_state and /diagnostics; service ~/enable.',
    CONTROLLER_SPECS)
"""Parse this node's own options (``argv`` without ROS arguments)."""


def main(args: Sequence[str] | None = None) -> None:
    """Run the node until Ctrl-C, SIGTERM or an external shutdown."""
    ros_node_main.run(CONTROLLER_NODE, lambda _options: ControllerNode(), parse_args, args)


if __name__ == '__main__':
    main()
