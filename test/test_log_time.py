# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""Per-message log times: wall receive times, or sim time through the /clock received."""

import struct

from orthosis_ntsm.bag.log_time import clock_sim_ns
from orthosis_ntsm.bag.log_time import ReceiveClock
from orthosis_ntsm.bag.log_time import StepProgress


def test_wall_clock_logs_each_receive_time_never_going_back():
    clock = ReceiveClock(sim_time=False)
    assert [clock.log_ns('a', t) for t in (10, 12, 11, 15)] == [10, 12, 12, 15]
    assert clock.log_ns('b', 11) == 11                 # monotonic per topic, not overall


def test_sim_time_takes_the_newest_clock_received_before_the_message():
    clock = ReceiveClock(sim_time=True)
    assert clock.log_ns('js', 5, lambda: 7) == 7      # before any /clock: the node's clock
    clock.on_clock(100, 1_000)
    clock.on_clock(200, 1_001)
    clock.on_clock(300, 1_002)
    # Received between the second and the third /clock: the second's sim time, even when
    # the recorder takes the message after the third.
    assert [clock.log_ns('cmd', t) for t in (150, 250, 299, 300, 999)] == [
        1_000, 1_001, 1_001, 1_002, 1_002]
    assert clock.log_ns('cmd', 120) == 1_002           # never back within a topic


def test_clock_message_decodes_both_byte_orders():
    little = b'\x00\x01\x00\x00' + struct.pack('<iI', 3, 250)
    big = b'\x00\x00\x00\x00' + struct.pack('>iI', 3, 250)
    assert clock_sim_ns(little) == clock_sim_ns(big) == 3_000_000_250


def test_on_sim_time_a_message_before_sim_time_starts_is_held_for_the_first_clock():
    # Lock-step: joint_states(t0) arrives before /clock(t0), when the node's clock still
    # reads 0. Logged at 0 it would stretch the bag back to 0; it waits for the first clock.
    clock = ReceiveClock(sim_time=True)
    assert clock.log_ns('js', 5, lambda: 0) is None
    clock.hold('js', 'first state')
    assert clock.release() == []                       # no clock yet
    clock.on_clock(10, 1_000_000_000)
    assert clock.release() == [('js', 1_000_000_000, 'first state')]
    assert clock.release() == []
    assert clock.log_ns('js', 20) == 1_000_000_000


def test_what_is_held_when_no_clock_ever_came_is_released_at_the_fallback():
    clock = ReceiveClock(sim_time=True)
    clock.hold('js', 'state')
    assert clock.release(fallback_ns=0) == [('js', 0, 'state')]


def test_a_batch_is_logged_as_its_messages_one_by_one_with_the_early_ones_held():
    received = [50, 40, 60, 60, 55, 70, 90]
    for sim_time in (False, True):
        one, batch = ReceiveClock(sim_time), ReceiveClock(sim_time)
        for clock in (one, batch):
            clock.on_clock(65, 1000)   # on sim time: the first two batches come before it
            clock.on_clock(80, 2000)
        expected = [one.log_ns('/a', t) for t in received[:3]], \
            [one.log_ns('/a', t) for t in received[3:]]
        logs, rows = batch.log_batch('/a', received[:3], ['r0', 'r1', 'r2'])
        logs2, rows2 = batch.log_batch('/a', received[3:], ['r3', 'r4', 'r5', 'r6'])
        if sim_time:
            assert expected == ([None, None, None], [None, None, 1000, 2000])
            assert (logs, rows, logs2, rows2) == ([], [], [1000, 2000], ['r5', 'r6'])
            # held for the first clock, and never before what the topic logged since
            assert [(t, at) for _, at, t in batch.release()] == [
                (f'r{i}', 2000) for i in range(5)]
        else:
            assert (logs + logs2, rows + rows2) == (
                expected[0] + expected[1], [f'r{i}' for i in range(7)])
            assert logs + logs2 == [50, 50, 60, 60, 60, 70, 90]


def test_clock_batch_notes_each_clock_before_logging_it():
    one, batch = ReceiveClock(True), ReceiveClock(True)
    expected = []
    for received, sim in ((10, 100), (20, 200), (20, 300), (15, 400)):
        one.on_clock(received, sim)
        expected.append(one.log_ns('/clock', received))
    assert batch.clock_batch('/clock', [10, 20, 20, 15], [100, 200, 300, 400]) == expected


def step_progress(newest: dict[str, int]) -> int | None:
    """Return the progress of a wall-clock recorder that wrote ``newest`` (log times)."""
    progress = StepProgress(sim_time=False)
    for topic, log_ns in newest.items():
        progress.wrote(topic, log_ns, log_ns)
    return progress.at()


def test_progress_is_the_slowest_per_step_topic():
    # The flake this fixes: progress was the newest log time on ANY topic, so the runner
    # stopped the publishers while 418 current_command and human_torque messages were still
    # on their way to a starved recorder. The slowest per-step topic counts; the reference
    # (ahead of the clock), /clock and /diagnostics do not.
    newest = {'/joint_states': 2_000, '/clock': 2_000, '/human_torque': 1_582,
              '/current_command': 1_590, '/controller_state': 1_600, '/reference': 2_100,
              '/diagnostics': 2_000}
    assert step_progress(newest) == 1_582
    assert step_progress({**newest, '/human_torque': 2_000}) == 1_590
    # Every leg's per-step topics count, by their last name component.
    legs = {'/rehab/left/joint_states': 5, '/rehab/right/joint_states': 3,
            '/rehab/left/current_command': 5, '/rehab/right/current_command': 4, '/clock': 5}
    assert step_progress(legs) == 3
    # A topic with no message yet does not hold it; none at all: nothing to report.
    assert step_progress({'/joint_states': 7, '/clock': 9}) == 7
    assert step_progress({}) is None
    # A recorder of none of the per-step topics reports its newest log time.
    assert step_progress({'/clock': 9, '/reference': 12}) == 12


def test_on_sim_time_a_topic_is_through_the_clock_sent_before_its_newest_message():
    # Seen at load 7: a /clock sample lost and resent, the commands meanwhile logged at the
    # last /clock received (1.353 s) while the rest came with the resend (1.434 s); the
    # simulator then held for the recorder, and the commands' log time held it for good.
    # By send time (one host's wall clock) the last command follows the 1.434 s /clock.
    progress = StepProgress(sim_time=True)
    progress.clocks([100], [1_353])
    progress.wrote('/current_command', 1_353, 150)           # sent after /clock 1.354 s
    progress.wrote('/joint_states', 1_353, 145)
    assert progress.at() == 1_353                            # /clock 1.354 s not in yet
    progress.clocks([110, 140], [1_354, 1_434])              # the resend
    progress.wrote('/joint_states', 1_434, 200)              # the simulator's republish
    progress.wrote('/controller_state', 1_434, 151)
    assert progress.time_of('/current_command') == 1_434
    assert progress.at() == 1_434
    # A message sent before sim time began (the first joint state goes out before the
    # first /clock) counts at the first /clock; before any /clock it does not count.
    early = StepProgress(sim_time=True)
    early.wrote('/joint_states', 1_000, 5)
    assert early.time_of('/joint_states') is None and early.at() == 1_000
    early.clocks([6], [1_000])
    assert early.at() == 1_000
