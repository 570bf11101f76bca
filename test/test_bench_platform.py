# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""bench_platform's stall attribution, on trace excerpts of the shape ftrace writes."""

from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'bench'))
from bench_platform import attribute, verdict  # noqa: E402

HEAD = '# tracer: nop\n#\n'
SLEEP = ('          python-26336   [000] d..2. 45249.513159: sched_switch: prev_comm=python '
         'prev_pid=26336 prev_prio=49 prev_state=S ==> next_comm=swapper/0 next_pid=0 '
         'next_prio=120\n')
WAKE = ('          <idle>-0       [000] dNh4. 45249.518115: sched_wakeup: comm=python '
        'pid=26336 prio=49 target_cpu=000\n')
RUN = ('          <idle>-0       [000] d..2. 45249.518141: sched_switch: prev_comm=swapper/0 '
       'prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=python next_pid=26336 '
       'next_prio=49\n')
MARK = ('          python-26336   [000] ...1. 45249.518563: tracing_mark_write: STALL 26336 0 '
        '45249.513145 45249.518152\n')
# Session 6, this VM: the loop slept at .513159 and its 1 ms timer woke it at .518115,
# with not one event on its CPU in between.


def test_a_silent_stall_is_the_hypervisor():
    found = attribute(HEAD + SLEEP + WAKE + RUN + MARK)
    assert found['cpu'] == 0
    assert abs(found['stall_ms'] - 5.007) < 1e-3
    assert abs(found['sleep_to_wake_ms'] - 4.956) < 1e-3
    assert abs(found['wake_to_run_ms'] - 0.026) < 1e-3
    assert found['other_tasks'] == {}
    assert found['silent_ms'] > 4.9
    assert 'hypervisor' in verdict(found)


def test_a_task_that_held_the_cpu_is_named():
    kworker_in = ('          <idle>-0       [000] d..2. 45249.513500: sched_switch: '
                  'prev_comm=swapper/0 prev_pid=0 prev_prio=120 prev_state=R ==> '
                  'next_comm=kworker/0:1 next_pid=77 next_prio=120\n')
    kworker_out = ('     kworker/0:1-77      [000] d..2. 45249.518130: sched_switch: '
                   'prev_comm=kworker/0:1 prev_pid=77 prev_prio=120 prev_state=S ==> '
                   'next_comm=python next_pid=26336 next_prio=49\n')
    wake_early = WAKE.replace('45249.518115', '45249.514200')
    wake_early = wake_early.replace('<idle>-0      ', 'kworker/0:1-77')
    found = attribute(HEAD + SLEEP + kworker_in + wake_early + kworker_out + MARK)
    assert abs(found['other_tasks']['kworker/0:1'] - 4.63) < 1e-2
    assert abs(found['wake_to_run_ms'] - 3.93) < 1e-2
    assert verdict(found).startswith('kworker/0:1 was on the CPU')


def test_a_trace_without_a_stall_marker_attributes_nothing():
    assert attribute(HEAD + SLEEP + WAKE + RUN) is None
