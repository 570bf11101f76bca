# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Controller safety layer: watchdog, input checks, soft limits, enable and e-stop.

Pure Python, no ROS. The controller node feeds :class:`SafetySupervisor` with what arrives
(joint states, references, e-stop, enable requests) and passes every current command
through :meth:`SafetySupervisor.gate` before publishing it. Times are seconds on a clock
the caller chooses (``now``); the supervisor never reads a clock itself.

States (:class:`SafetyState`): DISABLED (start, unless ``autostart``), ENABLED, FAULT and
ESTOP. Any state but ENABLED outputs exactly 0.0 A. FAULT and ESTOP are latched: only an
explicit ``enable(True)`` with fresh valid data and the e-stop released leaves them, and
nothing re-enables the output on its own.

A supervisor built ``managed`` (a lifecycle node's) is also *active* or not: it starts
inactive, :meth:`SafetySupervisor.activate` makes it active and, from DISABLED, enabled with
the same checks as ``enable(True)``; :meth:`SafetySupervisor.deactivate` makes it inactive
and DISABLED; ``enable(True)`` is refused while inactive. A latched FAULT or ESTOP is never
cleared by a transition alone: deactivate and activate leave it latched, a supervisor that
replaces another (lifecycle cleanup and configure) takes it over
(:meth:`SafetySupervisor.inherit`), and only ``enable(True)`` clears it.
"""

from __future__ import annotations

import enum
import math
from typing import Mapping, NamedTuple, Sequence

from orthosis_ntsm.core.params import check_safety_params
from orthosis_ntsm.core.params import RANGE_OF_MOTION
from orthosis_ntsm.core.params import SAFETY_PARAMS
from orthosis_ntsm.core.params import validated
from orthosis_ntsm.core.params import Value
from orthosis_ntsm.core.safety_checks import check_position_step
from orthosis_ntsm.core.safety_checks import check_reference
from orthosis_ntsm.core.safety_checks import JointSample
from orthosis_ntsm.core.safety_checks import Reason
from orthosis_ntsm.core.safety_checks import Rejection
from orthosis_ntsm.core.safety_checks import soft_current_bounds
from orthosis_ntsm.core.safety_checks import validate_joint_state
from orthosis_ntsm.core.safety_reference import ReferenceGuard
from orthosis_ntsm.core.safety_stats import TickStats
from orthosis_ntsm.core.topics import DEFAULT_JOINT
from orthosis_ntsm.errors import ParameterError

__all__ = ['check_safety_params', 'Diagnostics', 'JointSample', 'Reason', 'Rejection',
           'SAFETY_PARAMS', 'SafetyEvent', 'SafetyState', 'SafetySupervisor', 'TickStats',
           'check_reference', 'soft_current_bounds', 'validate_joint_state',
           'OK', 'WARN', 'ERROR', 'COMMAND_CONFLICT', 'STALE_REFERENCE', 'STATE_STALLED']

OK, WARN, ERROR = 0, 1, 2
"""diagnostic_msgs/DiagnosticStatus levels (the node sends ``bytes([level])``)."""

STATE_STALLED = 'state_stalled'
"""Fault reason of a watchdog outside the supervisor (the node's steady-clock stall check)."""

STALE_REFERENCE = 'stale_reference'
"""Fault reason: enabled and no valid reference for ``reference_timeout``."""

COMMAND_CONFLICT = 'command_conflict'
"""Fault reason: another node publishes on the command topic (core.watchdog.CommandPublishers)."""

_isfinite = math.isfinite


class SafetyState(str, enum.Enum):
    """Output state of the supervisor; only ENABLED lets current through."""

    DISABLED = 'DISABLED'
    ENABLED = 'ENABLED'
    FAULT = 'FAULT'
    ESTOP = 'ESTOP'


_DISABLED, _ENABLED, _FAULT, _ESTOP = SafetyState
_LEVEL = {_ENABLED: OK, _DISABLED: WARN, _FAULT: ERROR, _ESTOP: ERROR}
_MAX_EVENTS = 64


class SafetyEvent(NamedTuple):
    """A state change to log exactly once: ``level`` is OK/WARN/ERROR (info/warn/error)."""

    level: int
    message: str


class Diagnostics(NamedTuple):
    """Data of one diagnostic_msgs/DiagnosticStatus: level, message and key/value strings."""

    level: int
    message: str
    values: list[tuple[str, str]]


class SafetySupervisor:
    """
    The safety state machine between the control law and ``current_command``.

    Call from the node, all with the same clock for ``now`` [s]:

    - :meth:`on_joint_state` for every joint_states message (validates, counts rejections;
      a rejection other than ``missing_joint`` while ENABLED faults);
    - :meth:`on_reference` for every reference setpoint (a step or bad value while ENABLED
      faults), :meth:`on_malformed_reference` for a reference without one;
    - :meth:`set_estop` when the e-stop input changes; :meth:`enable` for ``~/enable``;
    - :meth:`gate` once per control tick, publishing what it returns (0.0 unless ENABLED);
    - :meth:`pop_event` after each call, logging each event once;
    - :meth:`diagnostics` at a few Hz.

    The watchdogs run in :meth:`gate`: ENABLED and no valid joint state for longer than
    ``state_timeout`` gives FAULT (``stale_state``), no valid reference for longer than
    ``reference_timeout`` FAULT (``stale_reference``), so a reference source that goes
    silent and comes back at another angle is never followed without a fresh enable. With
    sim time a dead simulator stops the clock, so pass a steady clock as ``now`` to make
    the watchdog fire.
    """

    def __init__(self, params: Mapping[str, Value] | None = None, *, joint: str = DEFAULT_JOINT,
                 rom: tuple[float, float] = RANGE_OF_MOTION, current_limit: float = 8.0,
                 period: float = 1e-3, stats_window: int = 2000,
                 use_velocity: bool = True, managed: bool = False) -> None:
        """
        Start DISABLED (``autostart``: ENABLED once a valid state and reference are in).

        ``use_velocity``: the controller takes the drive's velocity from joint_states, so a
        non-finite one is refused; false when it estimates velocity from the angle (see
        :func:`validate_joint_state`). Settable later as :attr:`use_velocity`.
        ``managed``: start inactive (a lifecycle node); else always active.
        """
        merged = validated(SAFETY_PARAMS, params)
        check_safety_params(merged, rom)
        if not (math.isfinite(current_limit) and current_limit > 0.0):
            raise ParameterError(f'current_limit = {current_limit!r} A must be finite and > 0')
        self.joint = joint
        self.use_velocity = bool(use_velocity)
        self.rom = (float(rom[0]), float(rom[1]))
        self.current_limit = float(current_limit)
        self.stats = TickStats(period, stats_window)
        self.limited_ticks = 0
        """Ticks on which the soft-limit guard changed the command."""
        self._state = _DISABLED
        self._autostart = bool(merged['autostart'])
        self._estop = False
        self._sample: JointSample | None = None
        self._last_seen: JointSample | None = None
        self._last_valid_now: float | None = None
        self._steady_since: float | None = None
        self._settle = float(merged['autostart_settle'])
        self._last_stamp: float | None = None
        self._state_rejection: Rejection | None = None
        self._reference = ReferenceGuard()
        self._period = float(period)
        self._rejections = dict.fromkeys(
            Reason.STATE + Reason.STATE_SEQUENCE + Reason.REFERENCE + Reason.REFERENCE_UNUSED, 0)
        self._faults = dict.fromkeys(
            (r for r in Reason.ALL + (STALE_REFERENCE, STATE_STALLED, COMMAND_CONFLICT)
             if r != Reason.MISSING_JOINT), 0)
        self._last_fault: Rejection | None = None
        self._events: list[SafetyEvent] = []
        self._late_seen = 0
        self._held_off: str | None = None
        self._active = not managed
        self._apply(merged)

    def _apply(self, merged: dict[str, Value]) -> None:
        self._params = merged
        self._timeout = merged['state_timeout']
        self._margin = merged['position_margin']
        self._soft_low = self.rom[0] + merged['soft_limit_margin']
        self._soft_high = self.rom[1] - merged['soft_limit_margin']
        self._k_position = merged['k_position']
        self._k_velocity = merged['k_velocity']
        self._max_velocity = merged['max_velocity']
        self._max_position_step = merged['max_position_step']
        self._reference_margin = merged['reference_margin']
        self._max_reference_velocity = merged['max_reference_velocity']
        self._reference_window = merged['reference_stamp_window']
        self._reference_timeout = merged['reference_timeout']

    @property
    def state(self) -> SafetyState:
        """Return the current state."""
        return self._state

    @property
    def active(self) -> bool:
        """Return False while a ``managed`` supervisor is not activated, else True."""
        return self._active

    @property
    def params(self) -> dict[str, Value]:
        """Return a copy of the safety parameters in force."""
        return dict(self._params)

    @property
    def sample(self) -> JointSample | None:
        """Return the last accepted joint sample, or None."""
        return self._sample

    def set_params(self, changes: Mapping[str, Value]) -> None:
        """
        Apply ``changes`` atomically, or raise ParameterError and keep the old values.

        ``autostart`` is read at construction only; changing it later has no effect.
        """
        merged = validated(SAFETY_PARAMS, {**self._params, **changes})
        check_safety_params(merged, self.rom)
        self._apply(merged)

    def on_joint_state(self, names: Sequence[str], position: Sequence[float],
                       velocity: Sequence[float], effort: Sequence[float], stamp: float,
                       now: float) -> JointSample | Rejection:
        """Validate one joint_states message received at ``now``; see validate_joint_state."""
        result = validate_joint_state(names, position, velocity, effort, stamp, self.joint,
                                      self._last_stamp, self.rom, self._margin,
                                      self.use_velocity)
        if result.__class__ is JointSample:
            # Judged against the last well-formed sample, accepted or not, so a restarted
            # source faults once and its data is then fresh again.
            previous, self._last_seen = self._last_seen, result
            result = check_position_step(result, previous, self._max_position_step,
                                         self._max_velocity) or result
        if result.__class__ is JointSample:
            self._sample = result
            if self._last_valid_now is None or not \
                    0.0 <= now - self._last_valid_now <= self._timeout:
                self._steady_since = now   # the first, or after a gap: settle again
            self._last_valid_now = now
            self._last_stamp = result.stamp
            self._state_rejection = None
            self._try_autostart(now)
            return result
        reason = result.reason
        self._rejections[reason] += 1
        if reason == Reason.MISSING_JOINT:
            return result  # maybe another joint's message; the watchdog covers absence
        self._state_rejection = result
        if reason == Reason.STAMP_BACKWARDS:
            self._last_stamp = float(stamp)  # a restarted source: judge the next against it
        self._fault(reason, 'joint state rejected: ' + result.message)
        return result

    def on_reference(self, theta_d: float, theta_d_dot: float, theta_d_ddot: float,
                     stamp: float, now: float) -> Rejection | None:
        """
        Check one reference setpoint received at ``now``; return None if accepted.

        A refused setpoint must not be used. A step or a bad value faults while ENABLED
        (0 A, latched); a stamp that does not advance or lies far from ``now`` is refused
        and counted only (see :mod:`orthosis_ntsm.core.safety_reference`).
        """
        result = self._reference.judge(
            theta_d, theta_d_dot, theta_d_ddot, stamp, now, self.rom, self._reference_margin,
            self._max_reference_velocity, self._reference_window, self._period,
            self._reference_timeout)
        if result is None:
            self._try_autostart(now)
            return None
        self._rejections[result.reason] += 1
        if result.reason not in Reason.REFERENCE_UNUSED:
            self._fault(result.reason, 'reference refused: ' + result.message)
        return result

    def on_malformed_reference(self, message: str) -> None:
        """Count a reference without a usable setpoint (no point, or not for our joint)."""
        self._rejections[self._reference.malformed(message).reason] += 1

    def set_estop(self, pressed: bool, now: float) -> None:
        """Report the e-stop input: pressed gives ESTOP, latched until enable() after release."""
        self._autostart = False
        if pressed and not self._estop:
            self._estop = True
            self._faults[Reason.ESTOP] += 1
            self._last_fault = Rejection(Reason.ESTOP, 'e-stop pressed')
            previous, self._state = self._state, _ESTOP
            self._event(ERROR, f'e-stop pressed: output 0 A (was {previous.value})')
        elif not pressed and self._estop:
            self._estop = False
            self._event(WARN, 'e-stop released: output stays 0 A until enabled')

    def enable(self, flag: bool, now: float) -> tuple[bool, str]:
        """
        Handle ``~/enable`` (std_srvs/SetBool): return ``(success, message)``.

        ``enable(True)`` succeeds only with the e-stop released, a valid joint state younger
        than ``state_timeout``, a valid reference younger than ``reference_timeout``, and
        neither the last joint state nor the last reference refused for its value; it
        leaves DISABLED, FAULT and ESTOP alike. ``enable(False)`` gives DISABLED (ESTOP
        while the e-stop is pressed).
        """
        self._autostart = False
        previous = self._state
        if not flag:
            if self._estop:
                return True, 'output is off: e-stop pressed'
            self._state = _DISABLED
            if previous is not _DISABLED:
                self._event(WARN, f'disabled on request (was {previous.value})')
            return True, f'disabled (was {previous.value})'
        if not self._active:
            return False, 'refused: the node is inactive; activate it (lifecycle)'
        if self._estop:
            return False, 'refused: e-stop is pressed; release it first'
        why = self._not_ready(now)
        if why is not None:
            return False, 'refused: ' + why
        if previous is _ENABLED:
            return True, 'already enabled'
        self._state = _ENABLED
        self._event(OK, f'enabled on request (was {previous.value})')
        return True, f'enabled (was {previous.value})'

    def activate(self, now: float) -> tuple[bool, str]:
        """
        Handle a lifecycle activate: return ``(success, message)``.

        From DISABLED the checks of ``enable(True)``; on success the supervisor is active
        and ENABLED. Refused (and always while the e-stop is pressed), it stays inactive in
        the state it was in. From a latched FAULT or ESTOP it becomes active with the output
        still latched at 0 A: no transition clears a latch, ``enable(True)`` with fresh
        valid data does.
        """
        self._autostart = False
        if self._estop:
            return False, 'refused: e-stop is pressed; release it first'
        if self._state is _FAULT or self._state is _ESTOP:
            self._active = True
            why = f' ({self._last_fault.reason})' if self._last_fault is not None else ''
            return True, (f'active; output stays {self._state.value}{why}, 0 A, until '
                          '~/enable true with fresh valid data')
        was, self._active = self._active, True
        ok, message = self.enable(True, now)
        if not ok:
            self._active = was
        return ok, message

    def inherit(self, previous: SafetySupervisor) -> None:
        """
        Take over the latch of the supervisor this one replaces (lifecycle cleanup, configure).

        A latched FAULT or ESTOP, its last fault, the fault counts, the e-stop input and a
        hold-off (another command publisher) carry over: a new configuration clears none.
        """
        self._estop = previous._estop
        self._held_off = previous._held_off
        self._last_fault = previous._last_fault
        self._faults.update(previous._faults)
        if previous._state is _FAULT or previous._state is _ESTOP:
            self._state = previous._state
            self._autostart = False

    def deactivate(self) -> str:
        """
        Handle a lifecycle deactivate: inactive, ENABLED becomes DISABLED; return a message.

        A latched FAULT or ESTOP stays latched (visible in :meth:`diagnostics`): no
        transition alone clears it.
        """
        self._autostart = False
        self._active = False
        previous = self._state
        if previous is _ENABLED:
            self._state = _DISABLED
            self._event(WARN, 'deactivated: output 0 A (was ENABLED)')
        return f'deactivated (output {self._state.value})'

    def gate(self, u: float, now: float,
             sample: JointSample | None = None) -> tuple[float, SafetyState]:
        """
        Return ``(current to publish [A], state)`` for command ``u`` at tick ``now``.

        Not ENABLED: exactly 0.0. ENABLED: the watchdogs (a stale joint state, a stale or
        refused reference) may fault (0.0); otherwise ``u``
        clamped to :func:`soft_current_bounds` at ``sample`` (default: the last accepted
        one; pass one with an estimated velocity when joint_states has none).
        """
        self.stats.record(now)
        if self._state is not _ENABLED:
            return 0.0, self._state
        age = now - self._last_valid_now
        if age > self._timeout:
            return self._trip(Reason.STALE_STATE, f'no valid joint state for {age:.4f} s '
                                                  f'(state_timeout {self._timeout:g} s)')
        if age < -self._timeout:
            # A state stamped a little ahead of the clock (played bags run 1-2 ms ahead of a
            # sim-time controller) is fresh; a clock behind by more than the timeout is not.
            return self._trip(Reason.CLOCK_BACKWARDS,
                              f'clock is {-age:.6f} s behind the last joint state')
        stale = self._reference_problem(now)
        if stale is not None:
            return self._trip(STALE_REFERENCE, stale)
        if sample is None:
            sample = self._sample
        theta, theta_dot = sample.position, sample.velocity
        if theta_dot is None:
            return self._trip(Reason.NO_VELOCITY, 'joint state has no velocity; pass an '
                                                  'estimate with JointSample.with_velocity')
        if not (_isfinite(theta) and _isfinite(theta_dot)):
            return self._trip(Reason.NON_FINITE,
                              f'guard input theta = {theta}, theta_dot = {theta_dot}')
        if not _isfinite(u):
            return self._trip(Reason.NON_FINITE_COMMAND, f'command u = {u}')
        low, high = soft_current_bounds(theta, theta_dot, self._soft_low, self._soft_high,
                                        self._k_position, self._k_velocity,
                                        self._max_velocity, self.current_limit)
        if u > high:
            self.limited_ticks += 1
            return high, _ENABLED
        if u < low:
            self.limited_ticks += 1
            return low, _ENABLED
        return u, _ENABLED

    def trip(self, reason: str, message: str) -> bool:
        """
        Latch FAULT for a watchdog outside the supervisor; return True if it faulted.

        Only ENABLED can fault (any other state already outputs 0 A); ``reason`` is a fault
        reason of :attr:`counts`, e.g. :data:`STATE_STALLED`.
        """
        if reason not in self._faults:
            raise ValueError(f'unknown fault reason {reason!r}')
        if self._state is not _ENABLED:
            return False
        self._fault(reason, message)
        return True

    def hold_off(self, why: str | None, reason: str = COMMAND_CONFLICT) -> bool:
        """
        Forbid the output for a reason outside the supervisor, or lift that (``why`` None).

        While forbidden, ``enable(True)`` and autostart are refused with ``why``, and an
        ENABLED output latches FAULT (``reason``); lifting it enables nothing. Return True
        if it faulted now.
        """
        self._held_off = why
        return why is not None and self.trip(reason, why)

    def diagnostics(self, now: float) -> Diagnostics:
        """
        Return the data of a DiagnosticStatus: state, tick statistics, counters.

        Level: ENABLED is OK (WARN if ticks were late since the previous call), DISABLED is
        WARN (the orthosis is not assisting), FAULT and ESTOP are ERROR. Periods are in ms.
        """
        state = self._state
        level = _LEVEL[state]
        late = self.stats.late_ticks - self._late_seen
        self._late_seen = self.stats.late_ticks
        fault = self._last_fault
        if state is _ENABLED:
            message = 'enabled'
            if late:
                level, message = WARN, f'enabled; {late} late ticks'
            stale = self._reference_problem(now)
            if stale is not None:
                level, message = WARN, f'{message}; {stale}'
        elif state is _DISABLED:
            message = 'disabled: output 0 A until enabled'
            why = self._not_ready(now) or (self._settling(now) if self._autostart else None)
            if why is not None:
                message += f' (not ready: {why})'
        elif state is _FAULT:
            message = f'FAULT ({fault.reason}): {fault.message}; 0 A until re-enabled'
        else:
            message = ('e-stop pressed: output 0 A' if self._estop
                       else 'e-stop released: output 0 A until enabled')
        age = math.nan if self._last_valid_now is None else now - self._last_valid_now
        reference_age = self._reference.age(now)
        rejection = self._state_rejection or self._reference.rejection
        stats = self.stats.summary()
        values = [('state', state.value), ('estop_pressed', str(self._estop)),
                  ('ready_to_enable', str(self._not_ready(now) is None)),
                  ('state_age_s', f'{age:.6f}'),
                  ('last_fault_reason', fault.reason if fault else ''),
                  ('last_fault', fault.message if fault else ''),
                  ('last_rejection', rejection.message if rejection else ''),
                  ('ticks', str(self.stats.ticks)),
                  ('period_p50_ms', f"{stats['period_p50'] * 1e3:.4f}"),
                  ('period_p99_ms', f"{stats['period_p99'] * 1e3:.4f}"),
                  ('period_max_ms', f"{stats['period_max'] * 1e3:.4f}"),
                  ('period_mean_ms', f"{stats['period_mean'] * 1e3:.4f}"),
                  ('late_ticks', str(self.stats.late_ticks)),
                  ('late_run_max', str(self.stats.late_run_max)),
                  ('limited_ticks', str(self.limited_ticks)),
                  ('reference_age_s',
                   f'{math.nan if reference_age is None else reference_age:.6f}')]
        values += [(f'faults.{reason}', str(n)) for reason, n in self._faults.items()]
        values += [(f'rejected.{reason}', str(n)) for reason, n in self._rejections.items()]
        return Diagnostics(level, message, values)

    @property
    def events_pending(self) -> bool:
        """Return True while state changes wait to be popped (:meth:`pop_event`)."""
        return bool(self._events)

    def pop_event(self) -> SafetyEvent | None:
        """Return the oldest state change not yet logged, or None."""
        return self._events.pop(0) if self._events else None

    def counts(self) -> dict[str, dict[str, int]]:
        """Return ``{'rejected': {reason: n}, 'faults': {reason: n}}``."""
        return {'rejected': dict(self._rejections), 'faults': dict(self._faults)}

    def _trip(self, reason: str, message: str) -> tuple[float, SafetyState]:
        self._fault(reason, message)
        return 0.0, self._state

    def _fault(self, reason: str, message: str) -> None:
        if self._state is not _ENABLED:
            return
        self._state = _FAULT
        self._faults[reason] += 1
        self._last_fault = Rejection(reason, message)
        self._event(ERROR, f'FAULT ({reason}): {message}; output 0 A until re-enabled')

    def _event(self, level: int, message: str) -> None:
        if len(self._events) >= _MAX_EVENTS:
            del self._events[0]
        self._events.append(SafetyEvent(level, message))

    def _not_ready(self, now: float) -> str | None:
        """Return why enabling is refused now (the state's and the reference's), or None."""
        problems = [why for why in (self._state_problem(now), self._reference_problem(now),
                                    self._held_off) if why is not None]
        return '; '.join(problems) if problems else None

    def _state_problem(self, now: float) -> str | None:
        if self._last_valid_now is None:
            return 'no valid joint state received yet'
        if self._state_rejection is not None:
            return f'the last joint state was rejected: {self._state_rejection.message}'
        age = now - self._last_valid_now
        if not 0.0 <= age <= self._timeout:
            return (f'no fresh joint state: the last valid one is {age:.4f} s old '
                    f'(state_timeout {self._timeout:g} s)')
        return None

    def _reference_problem(self, now: float) -> str | None:
        """Return why the reference in force is not valid and fresh, or None."""
        age = self._reference.age(now)
        rejection = self._reference.rejection
        why = f': {rejection.message}' if rejection is not None else ''
        if age is None:
            return 'no valid reference received yet' + why
        if rejection is not None and rejection.reason not in Reason.REFERENCE_UNUSED:
            return 'the last reference was refused' + why
        if age > self._reference_timeout:
            return (f'no valid reference for {age:.4f} s (reference_timeout '
                    f'{self._reference_timeout:g} s){why}')
        return None

    def _settling(self, now: float) -> str | None:
        """Return why autostart still waits for a steady joint-state stream, or None."""
        steady = 0.0 if self._steady_since is None else now - self._steady_since
        if steady >= self._settle:
            return None
        return (f'autostart waits for {self._settle:g} s of joint states without a gap '
                f'over state_timeout {self._timeout:g} s (steady for {steady:.3f} s)')

    def _try_autostart(self, now: float) -> None:
        """Enable once: ``autostart`` set, the inputs ready and the stream steady."""
        if self._autostart and self._state is _DISABLED and self._not_ready(now) is None \
                and self._settling(now) is None:
            self._autostart = False
            self._active = True     # a managed node activates itself (autostart)
            self._state = _ENABLED
            settled = f' after {self._settle:g} s of steady joint states' if self._settle else ''
            self._event(OK, 'autostart: enabled on a valid joint state and reference'
                        + settled)
