# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The platform's own floor for the real-time benches: a bare 1 kHz loop, and steal time.

A 1 kHz ``time.sleep`` loop that does nothing else, at the controller's SCHED_FIFO priority
when permitted, measured in the same run as the graph: the late ticks and period jitter of
a loop with no work are the machine's (on a VM, mostly CPU time the hypervisor stole,
which ``/proc/stat`` counts).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

LOOP = '''
import json, os, time
try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
    fifo = True
except OSError:
    fifo = False
end = time.monotonic() + {seconds}
last = time.monotonic()
periods = []
while last < end:
    time.sleep(0.001)
    now = time.monotonic()
    periods.append(now - last)
    last = now
print(json.dumps({{'periods': periods, 'fifo': fifo}}))
'''


def steal_seconds() -> float:
    """Return the CPU time the hypervisor took from this machine since boot [s]."""
    with open('/proc/stat', encoding='ascii') as stat:
        fields = stat.readline().split()
    return int(fields[8]) / os.sysconf('SC_CLK_TCK') if len(fields) > 8 else math.nan


def bare_loop(seconds: float) -> dict:
    """
    Run the bare loop for ``seconds``; return its figures.

    Keys: ticks, late (period more than 5 ms over 1 ms), run_max (longest run of late
    ticks), period_p99_us, period_error_p99_us, fifo, seconds, steal_s.
    """
    steal = steal_seconds()
    done = subprocess.run([sys.executable, '-c', LOOP.format(seconds=seconds)],
                          capture_output=True, text=True, check=True)
    data = json.loads(done.stdout)
    periods = sorted(data['periods'])
    errors = sorted(abs(p - 1e-3) for p in data['periods'])
    late = run = run_max = 0
    for period in data['periods']:
        if period - 1e-3 > 5e-3:
            late, run = late + 1, run + 1
            run_max = max(run_max, run)
        else:
            run = 0
    p99 = int(0.99 * (len(periods) - 1)) if periods else 0
    return {'ticks': len(periods), 'late': late, 'run_max': run_max,
            'period_p99_us': periods[p99] * 1e6 if periods else math.nan,
            'period_error_p99_us': errors[p99] * 1e6 if errors else math.nan,
            'fifo': data['fifo'], 'seconds': seconds, 'steal_s': steal_seconds() - steal}


def describe(floor: dict) -> str:
    """Return one line about a :func:`bare_loop` result."""
    scheduling = 'SCHED_FIFO 50' if floor['fifo'] else 'normal scheduling'
    return (f"baseline, a bare 1 kHz sleep loop alone for {floor['seconds']:g} s "
            f"({scheduling}): period p99 {floor['period_p99_us']:.0f} us (|error| "
            f"{floor['period_error_p99_us']:.0f} us), {floor['late']} ticks > 5 ms late, "
            f"longest run {floor['run_max']}, steal {floor['steal_s']:.2f} s")
