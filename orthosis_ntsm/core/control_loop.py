# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The controller node's logic without ROS: inputs judged, ticks run, parameter changes applied.

:class:`ControlLoop` holds the core controller, the safety supervisor, the joint states and
references received, the lock-step pending-tick rule and the stall watchdog. The node
(:mod:`orthosis_ntsm.nodes.controller`) turns messages into calls and results into
messages. Every time is passed in: the node's clock in ns (sim time in lock-step) and the
wall as ``time.monotonic()`` seconds.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

from orthosis_ntsm.core.controller_state import state_row
from orthosis_ntsm.core.controllers import Controller
from orthosis_ntsm.core.law import LawOutput
from orthosis_ntsm.core.lockstep import PendingTicks
from orthosis_ntsm.core.lockstep import TickDecision
from orthosis_ntsm.core.param_sets import ControllerParams
from orthosis_ntsm.core.param_sets import gains_of
from orthosis_ntsm.core.param_sets import make_controller
from orthosis_ntsm.core.params import NTSM_PARAMS
from orthosis_ntsm.core.params import PID_PARAMS
from orthosis_ntsm.core.safety import ERROR
from orthosis_ntsm.core.safety import JointSample
from orthosis_ntsm.core.safety import Reason
from orthosis_ntsm.core.safety import SAFETY_PARAMS
from orthosis_ntsm.core.safety import SafetyState
from orthosis_ntsm.core.safety import SafetySupervisor
from orthosis_ntsm.core.safety import STATE_STALLED
from orthosis_ntsm.core.safety import TickStats
from orthosis_ntsm.core.stamped import setpoint_of
from orthosis_ntsm.core.stamped import StampBuffer
from orthosis_ntsm.core.throttle import EventOutlet
from orthosis_ntsm.core.watchdog import CommandPublishers
from orthosis_ntsm.core.watchdog import silent_output
from orthosis_ntsm.core.watchdog import StallWatchdog

GAINS = frozenset(spec.name for spec in NTSM_PARAMS + PID_PARAMS)
SAFETY = tuple(spec.name for spec in SAFETY_PARAMS)
REBUILD = frozenset({'law', 'rate_hz', 'current_limit', 'filter_cutoff_hz',
                     'velocity_estimator', 'velocity_cutoff_hz', 'levant_lipschitz',
                     'observer_bandwidth_hz', 'observer_input_gain', 'kalman_disturbance_psd',
                     'sensor_counts', 'sensor_placement', 'sensor_gear', 'sensor_noise',
                     'sensor_boundary_layer'})
"""Parameters whose change builds a new core controller (filters and estimator restart)."""

COUNTERS = ('ticks', 'repeated_ticks', 'pending_ticks', 'pending_timeouts',
            'pending_abandoned', 'reference_malformed', 'reference_held',
            'stall_zero_commands')
"""Node-level counters, published in the diagnostics."""

STALL_CHECK_PERIOD = 0.005
"""Period of the steady-clock stall check [s] (200 Hz, whatever the control rate)."""

PENDING_TIMEOUT = 1.0
"""Wall seconds after which a pending lock-step tick completes with the data at hand."""

REFERENCE_HOLD_AFTER = 0.1
"""Real time: a reference older than this [s] is held (theta_d fixed, derivatives 0)."""


def overdue_line(t_ns: int) -> str:
    """Return the warning for a lock-step tick completed after ``PENDING_TIMEOUT``."""
    return (f'tick at {t_ns / 1e9:.6f} s waited {PENDING_TIMEOUT:g} s for '
            'joint_states/reference; completing it with the data at hand')


class Tick(NamedTuple):
    """One completed tick: the command to publish and what controller_state reports."""

    u: float
    u_law: float
    state: SafetyState
    output: LawOutput | None
    setpoint: tuple[float, float, float]
    t: float
    sample_stamp: float

    def row(self, clock_now: float) -> list[float]:
        """Return the controller_state row; the state's age is judged at ``clock_now`` [s]."""
        age = clock_now - self.sample_stamp if self.output is not None else math.nan
        return state_row(self.output, self.u, self.u_law, self.state, self.setpoint, self.t,
                         age)


class ControlLoop:
    """The NTSM (or PID) loop of one joint with its safety layer, fed and ticked by a node."""

    def __init__(self, params: ControllerParams, lockstep: bool, wall: float,
                 managed: bool = False) -> None:
        """
        Build the controller and supervisor from the controller's parameter object.

        ``managed`` (a lifecycle node): the supervisor starts inactive, see :meth:`activate`.
        """
        self.params = params
        self.lockstep = lockstep
        self.ticks = PendingTicks(lockstep)
        self.controller: Controller = make_controller(params)
        safety = params.as_dict(SAFETY_PARAMS)
        if lockstep:
            safety['autostart_settle'] = 0.0   # one period per state by construction
        self.supervisor = SafetySupervisor(
            safety, joint=params.joint_name, current_limit=params.current_limit,
            period=1.0 / params.rate_hz, use_velocity=not params.estimate_velocity,
            managed=managed)
        self.watchdog = StallWatchdog(STALL_CHECK_PERIOD, wall)
        self.states = StampBuffer()
        self.references = StampBuffer()
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.last_output: LawOutput | None = None
        """Law output of the last completed tick (None when it had no data)."""
        self.publishers = CommandPublishers()
        """The graph's count of publishers on current_command (this node's included)."""
        self.outlet = EventOutlet()
        self._enabled_wall: float | None = None
        """Wall time at which the output was seen enabled (None while it is not)."""
        self.zero_due = False
        """Deactivated: the next completed tick still goes out (with 0 A)."""

    def start_line(self) -> str:
        """Return the line the node logs at start: law, rate, joint, clock, output."""
        params = self.params
        clock = 'lock-step (sim time)' if self.lockstep else 'real time'
        settle = self.supervisor.params['autostart_settle']   # 0 in lock-step
        autostart = (f' (autostart on a valid joint state and reference, after {settle:g} s '
                     'of steady joint states)' if params.autostart else '')
        return (f'law {params.law} at {params.rate_hz:g} Hz on joint {params.joint_name!r}, '
                f'{clock}, output {self.supervisor.state.value}' + autostart)

    @property
    def enabled(self) -> bool:
        """Return True while the output is enabled."""
        return self.supervisor.state is SafetyState.ENABLED

    @property
    def active(self) -> bool:
        """Return True while the loop's commands go out (lifecycle active)."""
        return self.supervisor.active

    @property
    def commanding(self) -> bool:
        """Return True while a tick's command goes out: active, or the 0 A after deactivate."""
        return self.supervisor.active or self.zero_due

    def activate(self, clock_ns: int) -> tuple[bool, str]:
        """Handle the lifecycle activate, see SafetySupervisor; return (success, message)."""
        return self.supervisor.activate(self.now(clock_ns))

    def inherit(self, previous: ControlLoop) -> None:
        """
        Take over what a new configuration must not clear from the loop this one replaces.

        The supervisor's latch (:meth:`SafetySupervisor.inherit`) and the count of command
        publishers behind a ``command_conflict`` hold-off, so the next graph count lifts
        or keeps that hold-off as it would have on the old loop.
        """
        self.supervisor.inherit(previous.supervisor)
        self.publishers = previous.publishers

    def deactivate(self) -> str:
        """Lifecycle deactivate: 0 A from the next tick on; a latched FAULT stays latched."""
        self.controller.law.reset()
        self.zero_due = True
        return self.supervisor.deactivate()

    # -- parameters --------------------------------------------------------------------

    def apply(self, params: ControllerParams) -> ControllerParams:
        """Take a new parameter object in force; return the previous one."""
        previous, self.params = self.params, params
        changed = params.changed(previous)
        if changed & REBUILD:
            self.controller = make_controller(params)
        else:
            if changed & GAINS:
                self.controller.law.set_gains(gains_of(params))
            self.controller.estimate_velocity = params.estimate_velocity
        self.supervisor.use_velocity = not params.estimate_velocity
        safety = {name: params.value(name) for name in changed & set(SAFETY)}
        if safety:
            self.supervisor.set_params(safety)
        self.supervisor.current_limit = params.current_limit
        if params.joint_name != previous.joint_name:
            self.supervisor.joint = params.joint_name
            self.states.clear()
            self.ticks.forget_states()
        if params.rate_hz != previous.rate_hz:
            self.supervisor.stats = TickStats(1.0 / params.rate_hz)
        return previous

    # -- inputs ------------------------------------------------------------------------

    def now(self, clock_ns: int, stamp_ns: int | None = None) -> float:
        """
        Return the time [s] to give the supervisor for an event outside a tick.

        Real time: the node's clock. Lock-step: never earlier than the newest joint-state
        stamp, because the simulator publishes joint_states(t) before /clock(t) and a
        state judged at the previous clock value would look older than it is.
        """
        if self.lockstep:
            for candidate in (stamp_ns, self.ticks.state_seen_ns):
                if candidate is not None and candidate > clock_ns:
                    clock_ns = candidate
        return clock_ns / 1e9

    def on_joint_state(self, names: Sequence[str], position: Sequence[float],
                       velocity: Sequence[float], effort: Sequence[float], t_ns: int,
                       clock_ns: int, wall: float) -> None:
        """Judge a joint state stamped ``t_ns``; keep it if valid."""
        result = self.supervisor.on_joint_state(names, position, velocity, effort, t_ns / 1e9,
                                                self.now(clock_ns, t_ns))
        if isinstance(result, JointSample):
            self.states.add(t_ns, result)
            self.watchdog.saw_state(wall)
        elif result.reason == Reason.STAMP_BACKWARDS:
            self.states.clear()
        if isinstance(result, JointSample) or result.reason != Reason.MISSING_JOINT:
            # Any message for our joint, accepted or not, completes a pending tick: a bad
            # one faults the output instead of stalling the lock-step loop.
            self.ticks.saw_state(t_ns, restarted=not isinstance(result, JointSample)
                                 and result.reason == Reason.STAMP_BACKWARDS)

    def on_reference(self, msg, clock_ns: int) -> str | None:
        """Judge a JointTrajectory reference; return a warning to log (the first of a kind)."""
        joint = self.params.joint_name
        setpoint = setpoint_of(msg, joint)
        if setpoint is None:
            self.counters['reference_malformed'] += 1
            why = (f'reference ignored: needs one point with a position for {joint!r} '
                   f'(joint_names {list(msg.joint_names)})')
            self.supervisor.on_malformed_reference(why)
            first = self.counters['reference_malformed'] == 1
            return why + '; further ones are only counted' if first else None
        refusal = self.supervisor.on_reference(
            setpoint.theta_d, setpoint.theta_d_dot, setpoint.theta_d_ddot,
            setpoint.stamp_ns / 1e9, self.now(clock_ns))
        if refusal is None:
            self.references.add(setpoint.stamp_ns, setpoint)
        elif refusal.reason in Reason.REFERENCE_UNUSED:
            first = self.supervisor.counts()['rejected'][refusal.reason] == 1
            return (f'reference refused ({refusal.reason}): {refusal.message}; further ones '
                    'are only counted') if first else None   # not used, no tick waits on it
        self.ticks.saw_reference(setpoint.stamp_ns)
        return None

    # -- ticks -------------------------------------------------------------------------

    def tick(self, t_ns: int, wall: float) -> TickDecision:
        """Decide what the timer tick at ``t_ns`` does (lock-step: run, wait or repeat)."""
        decision = self.ticks.tick(t_ns, round(1e9 * self.controller.dt), wall)
        self.counters['pending_abandoned'] = self.ticks.abandoned
        if decision is TickDecision.REPEATED:
            self.counters['repeated_ticks'] += 1
        elif decision is TickDecision.PENDING:
            self.counters['pending_ticks'] += 1
        return decision

    def take_ready(self) -> int | None:
        """Return the pending tick's time [ns] once its data is in, else None."""
        return self.ticks.take_ready()

    def take_overdue(self, wall: float) -> int | None:
        """Return a tick that waited ``PENDING_TIMEOUT`` for its data, to run with what is in."""
        t_ns = self.ticks.take_overdue(wall, PENDING_TIMEOUT)
        if t_ns is not None:
            self.counters['pending_timeouts'] += 1
        return t_ns

    def complete(self, t_ns: int, wall: float) -> Tick:
        """Run one control step for the tick at ``t_ns``: law, then the safety gate."""
        dt = self.ticks.ran(t_ns)
        if dt is None:
            dt = self.controller.dt
        self.watchdog.ticked(wall)
        if self.lockstep:
            sample = self.states.at_or_before(t_ns)
            setpoint = self.references.at_or_before(t_ns)
        else:
            sample = self.states.newest()
            setpoint = self.references.newest()
        output = None
        u_law = 0.0
        desired = (math.nan, math.nan, math.nan)
        guard_sample = sample
        if sample is not None and setpoint is not None:
            if not self.lockstep and abs(t_ns - setpoint.stamp_ns) > REFERENCE_HOLD_AFTER * 1e9:
                self.counters['reference_held'] += 1
                desired = (setpoint.theta_d, 0.0, 0.0)
            else:
                desired = setpoint.at(t_ns)
            output = self.controller.step(sample.position, sample.velocity, *desired, dt)
            u_law = output.u
            if output.valid:
                guard_sample = sample.with_velocity(desired[1] - output.e_dot)
        u, state = self.supervisor.gate(u_law, t_ns / 1e9, guard_sample)
        self.controller.applied_current = u
        if state is not SafetyState.ENABLED:
            self.controller.law.reset()
        self.last_output = output
        self.zero_due = False
        self.counters['ticks'] += 1
        return Tick(u, u_law, state, output, desired, t_ns / 1e9,
                    sample.stamp if output is not None else math.nan)

    # -- watchdogs and diagnostics ----------------------------------------------------

    def check_stall(self, wall: float) -> bool:
        """Latch FAULT (``state_stalled``) if the watchdog says so; True when it tripped now."""
        self._note_enabled(wall)
        timeout = self.params.stall_timeout
        quiet = self.watchdog.check(wall, timeout, self.enabled, self.ticks.answered())
        if quiet is None or not self.supervisor.trip(
                STATE_STALLED, f'no joint state for {quiet:.4f} s of wall time after the '
                               f'last command (stall_timeout {timeout:g} s)'):
            return False
        self.controller.law.reset()
        return True

    def take_events(self, wall: float) -> tuple[list[tuple[int, str]], bool]:
        """
        Return the safety events to log (rate-limited) and whether to send diagnostics now.

        However fast the inputs come (an e-stop toggled 1000 times), the node says at most
        ``LOG_BURST`` lines a second and one status per ``DIAGNOSTICS_INTERVAL`` on events
        (core.throttle), so the callbacks stay short and the next tick's 0 A goes out.
        """
        if not self.supervisor.events_pending:   # the outlet has nothing to say then
            return [], False
        events = []
        while (event := self.supervisor.pop_event()) is not None:
            events.append(event)
        return self.outlet.take(events, wall)

    def _note_enabled(self, wall: float) -> None:
        """Keep the wall time the output was first seen enabled, None while it is not."""
        if not self.enabled:
            self._enabled_wall = None
        elif self._enabled_wall is None:
            self._enabled_wall = wall

    def check_publishers(self, count: int) -> tuple[bool, str] | None:
        """
        Take the graph's count of publishers on current_command, this node's included.

        More than one: the output latches FAULT (``command_conflict``) and enabling is
        refused until one is left. Return ``(conflict, line to log)`` when that changed.
        """
        change = self.publishers.update(count)
        if change is not None:
            self.supervisor.hold_off(self.publishers.problem)
        return change

    def diagnostics(self, now: float, wall: float) -> tuple[int, str, list[tuple]]:
        """Return (level, message, key-values) of the safety layer and the loop."""
        report = self.supervisor.diagnostics(now)
        level, message = report.level, report.message
        self._note_enabled(wall)
        # Silent since the later of the last command and the enable: a sim-time controller
        # enabled while /clock stands still has not been silent for the wait before.
        last = self.watchdog.tick_wall
        if self._enabled_wall is not None:
            last = max(last, self._enabled_wall)
        silent = silent_output(self.enabled, wall, last, self.controller.dt,
                               self.params.stall_timeout)
        if silent is not None:
            level, message = ERROR, f'{silent}; {message}'
        if self.publishers.problem is not None:
            level, message = ERROR, f'{self.publishers.problem}; {message}'
        values = list(report.values) + list(self.counters.items()) + [
            ('command_publishers', str(self.publishers.count)),
            ('lifecycle', 'active' if self.active else 'inactive'),
            ('law', self.params.law), ('rate_hz', f'{self.params.rate_hz:g}'),
            ('joint_name', self.params.joint_name),
            ('clock', 'sim time' if self.lockstep else 'system'),
            ('answer_max_ms', f'{self.watchdog.answer_max * 1e3:.3f}'),
            ('stall_timeout_s', f'{self.params.stall_timeout:g}')]
        return level, message, values
