# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The controller's lock-step pending-tick rule (doc/lockstep.md), without ROS.

A tick at t runs once a joint state and a reference stamped >= t have arrived; until then
it is pending, and the message that completes it runs it. So a lock-step run is
bit-identical whatever order /clock, joint_states and reference arrive in. A tick already
handled (a /clock published again, or a stale one) gives no second command. In real time
a tick never waits.
"""

from __future__ import annotations

import enum


class TickDecision(enum.Enum):
    """What to do with a tick of the node's clock."""

    RUN = 'run'
    PENDING = 'pending'
    REPEATED = 'repeated'


class PendingTicks:
    """The newest input stamps and the tick waiting for them; all times in ns."""

    def __init__(self, lockstep: bool) -> None:
        """Start with nothing seen; ``lockstep``: ticks wait for their inputs."""
        self.lockstep = lockstep
        self.state_seen_ns: int | None = None
        """Newest stamp of a joint state for our joint (accepted or not)."""
        self.reference_seen_ns: int | None = None
        """Newest stamp of a well-formed reference (accepted or not)."""
        self.pending_ns: int | None = None
        """The tick waiting for its inputs, or None."""
        self.pending_since = 0.0
        """Wall time [s] at which the pending tick began to wait."""
        self.last_tick_ns: int | None = None
        """The last tick that ran."""
        self.abandoned = 0
        """Pending ticks given up because a later tick came first."""

    def saw_state(self, t_ns: int, restarted: bool = False) -> None:
        """Note a joint state stamped ``t_ns``; ``restarted``: its time went backwards."""
        if restarted or self.state_seen_ns is None or t_ns > self.state_seen_ns:
            self.state_seen_ns = t_ns

    def forget_states(self) -> None:
        """Forget the joint states seen (another joint was selected)."""
        self.state_seen_ns = None

    def saw_reference(self, t_ns: int) -> None:
        """Note a well-formed reference stamped ``t_ns``."""
        if self.reference_seen_ns is None or t_ns > self.reference_seen_ns:
            self.reference_seen_ns = t_ns

    def ready(self, t_ns: int) -> bool:
        """Return True when a joint state and a reference stamped >= ``t_ns`` arrived."""
        return (self.state_seen_ns is not None and self.state_seen_ns >= t_ns
                and self.reference_seen_ns is not None and self.reference_seen_ns >= t_ns)

    def answered(self) -> bool:
        """Return True when a tick is pending and its joint state is in (not a stall)."""
        return (self.pending_ns is not None and self.state_seen_ns is not None
                and self.state_seen_ns >= self.pending_ns)

    def repeated(self, t_ns: int, period_ns: int) -> bool:
        """Return True when ``t_ns`` is a tick already handled (not a restarted sim time)."""
        last = self.last_tick_ns
        return last is not None and last - 2 * period_ns <= t_ns <= last

    def tick(self, t_ns: int, period_ns: int, wall: float) -> TickDecision:
        """Judge the tick at ``t_ns`` at wall time ``wall`` [s]."""
        if self.lockstep and (t_ns == self.pending_ns or self.repeated(t_ns, period_ns)):
            return TickDecision.REPEATED
        if self.pending_ns is not None:
            self.abandoned += 1
            self.pending_ns = None
        if self.lockstep and not self.ready(t_ns):
            self.pending_ns = t_ns
            self.pending_since = wall
            return TickDecision.PENDING
        return TickDecision.RUN

    def take_ready(self) -> int | None:
        """Return the pending tick if its inputs are in now (it is no longer pending)."""
        if self.pending_ns is not None and self.ready(self.pending_ns):
            t_ns, self.pending_ns = self.pending_ns, None
            return t_ns
        return None

    def take_overdue(self, wall: float, timeout: float) -> int | None:
        """Return the pending tick if it waited more than ``timeout`` [s] (no longer pending)."""
        if self.pending_ns is not None and wall - self.pending_since > timeout:
            t_ns, self.pending_ns = self.pending_ns, None
            return t_ns
        return None

    def ran(self, t_ns: int) -> float | None:
        """Note that the tick at ``t_ns`` ran; return the time step [s] since the last one."""
        last, self.last_tick_ns = self.last_tick_ns, t_ns
        return None if last is None else (t_ns - last) / 1e9
