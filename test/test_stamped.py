# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""The controller's stamped inputs: setpoints carried to a tick, newest-before look-ups."""

import math

import pytest

from orthosis_ntsm.core.reference import SinusoidReference
from orthosis_ntsm.core.stamped import Setpoint, StampBuffer


def test_setpoint_is_exact_at_its_stamp_and_carried_after_it():
    ref = SinusoidReference()
    setpoint = Setpoint(1_000_000_000, *ref.sample(0.0))
    assert setpoint.at(1_000_000_000) == ref.sample(0.0)
    # 10 ms on: within the Taylor remainder A w^3 h^3 / 6 of the paper's sinusoid
    carried = setpoint.at(1_010_000_000)
    assert carried[0] == pytest.approx(ref.sample(0.01)[0], abs=math.pi / 6 * 1e-6 / 6)
    assert carried[2] == setpoint.theta_d_ddot


def test_buffer_gives_the_newest_item_at_or_before_a_time():
    buffer = StampBuffer(size=3)
    assert buffer.newest() is None and buffer.at_or_before(5) is None
    for stamp in (10, 20, 30, 40):
        buffer.add(stamp, f'item{stamp}')
    assert buffer.newest() == 'item40'
    assert buffer.at_or_before(35) == 'item30' and buffer.at_or_before(40) == 'item40'
    assert buffer.at_or_before(15) is None          # item10 fell out (size 3)


def test_an_older_stamp_restarts_the_buffer():
    # A restarted simulator starts its clock again: old items must not be used.
    buffer = StampBuffer()
    buffer.add(100, 'old')
    buffer.add(50, 'new')
    assert buffer.at_or_before(100) == 'new' and buffer.at_or_before(49) is None
    buffer.clear()
    assert buffer.newest() is None
