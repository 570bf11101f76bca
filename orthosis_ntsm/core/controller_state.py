# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""What the controller publishes on controller_state each tick: labels, codes, one row."""

from __future__ import annotations

import math

from orthosis_ntsm.core.law import LawOutput
from orthosis_ntsm.core.safety import SafetyState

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


def state_row(out: LawOutput | None, u: float, u_law: float, state: SafetyState,
              setpoint: tuple[float, float, float], now: float, state_age: float,
              ) -> list[float]:
    """Return one controller_state row in STATE_FIELDS order (NaN where the law did not run)."""
    theta_d, theta_d_dot, theta_d_ddot = setpoint
    nan = math.nan
    if out is None:
        e = e_dot = s = p = u_raw = theta = theta_dot = nan
        saturated = 0.0
    else:
        e, e_dot, s, p, u_raw = out.e, out.e_dot, out.s, out.p, out.u_raw
        saturated = 1.0 if out.saturated else 0.0
        theta, theta_dot = theta_d - e, theta_d_dot - e_dot
    return [e, e_dot, s, p, u_raw, u, saturated, STATE_CODES[state], theta, theta_dot,
            theta_d, theta_d_dot, theta_d_ddot, u_law, now, state_age]
