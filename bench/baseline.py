# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The platform's own floor for the real-time benches: a bare 1 kHz loop, and steal time.

A 1 kHz ``time.sleep`` loop that does nothing else, at the controller's SCHED_FIFO priority
when permitted, measured in the same run as the graph: the late ticks and period jitter of
a loop with no work are the machine's. On a virtual machine they are mostly pauses of the
virtual CPU (bench_platform.py traces them), of which ``/proc/stat`` counts only part as
stolen.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
import re
import subprocess
import sys

LOOP = """
import json, os, time
try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
    fifo = True
except OSError:
    fifo = False
trace = {trace!r}
marker = open(trace + '/trace_marker', 'w') if trace else None
end = time.monotonic() + {seconds}
last = time.monotonic()
wall_offset = time.time() - last
periods = []
while last < end:
    time.sleep(0.001)
    now = time.monotonic()
    periods.append(now - last)
    if marker is not None and now - last > {stall}:
        cpu = open('/proc/self/stat').read().rsplit(')', 1)[1].split()[36]
        marker.write(f'STALL {{os.getpid()}} {{cpu}} {{last:.6f}} {{now:.6f}}\\n')
        marker.close()
        open(trace + '/tracing_on', 'w').write('0')
        marker = None
    last = now
print(json.dumps({{'periods': periods, 'fifo': fifo, 'start': last - sum(periods),
                  'wall_offset': wall_offset}}))
"""
"""
The bare loop. It prints its periods, its start (CLOCK_MONOTONIC) and the wall clock's
offset from CLOCK_MONOTONIC, so its stalls can be set beside stamps of the wall clock.
Given a tracefs directory, at its first period over ``stall`` seconds it writes
``STALL pid cpu start end`` (CLOCK_MONOTONIC) into the trace and stops tracing.
"""


GRID_LOOP = """
import json, os, time
try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
except OSError:
    pass
P, offset, spin = 1_000_000, {offset_ns}, {spin_ns}
end = time.time_ns() + {seconds} * 10**9
due = (time.time_ns() // P + 2) * P + offset
late = []
while due < end:
    wait = due - spin - time.time_ns()
    if wait > 0:
        time.sleep(wait / 1e9)
    while time.time_ns() < due:
        pass
    now = time.time_ns()
    late.append(now - due)
    while due <= now:
        due += P
print(json.dumps(late))
"""


def start_grid_loop(seconds: float, offset: float = 3e-4,
                    spin: float = 3e-4) -> subprocess.Popen:
    """
    Start, in the background, a bare loop ticking as the nodes do (grid + busy-wait).

    It does nothing but tick at SCHED_FIFO 50 on whole milliseconds plus ``offset``, waking
    ``spin`` early. Run beside the graph, its lateness is what the platform under that
    load allows any loop; :func:`grid_loop_result` reads it.
    """
    code = GRID_LOOP.format(offset_ns=round(offset * 1e9), spin_ns=round(spin * 1e9),
                            seconds=seconds)
    return subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True)


def grid_loop_result(loop: subprocess.Popen) -> dict:
    """Wait for a :func:`start_grid_loop` loop; return its lateness figures [us]."""
    out, _ = loop.communicate()
    late = sorted(x / 1e3 for x in json.loads(out))
    if not late:
        return {'ticks': 0}
    at = {q: late[int(q / 100 * (len(late) - 1))] for q in (50, 90, 99, 99.9)}
    return {'ticks': len(late), **{f'late_p{q}_us': v for q, v in at.items()},
            'over_100us_fraction': sum(x > 100.0 for x in late) / len(late)}


def steal_seconds() -> float:
    """Return the CPU time stolen from this machine since boot (/proc/stat steal) [s]."""
    with open('/proc/stat', encoding='ascii') as stat:
        fields = stat.readline().split()
    return int(fields[8]) / os.sysconf('SC_CLK_TCK') if len(fields) > 8 else math.nan


def preemption_model() -> str:
    """
    Return the kernel's preemption model, and where it was read.

    A SCHED_FIFO thread woken while the kernel runs other code on its CPU waits, under
    ``none`` or ``voluntary``, until that code reaches a preemption point; ``full`` and
    ``PREEMPT_RT`` preempt it at once.
    """
    if Path('/sys/kernel/realtime').exists():
        return 'PREEMPT_RT (/sys/kernel/realtime)'
    try:
        chosen = re.search(r'\((\w+)\)', Path('/sys/kernel/debug/sched/preempt').read_text())
        if chosen:
            return f'{chosen.group(1)} (/sys/kernel/debug/sched/preempt)'
    except OSError:
        pass
    version = os.uname().version
    if 'PREEMPT_DYNAMIC' in version:
        try:
            boot = subprocess.run(['dmesg'], capture_output=True, text=True).stdout
        except OSError:
            boot = ''
        chosen = re.search(r'Dynamic Preempt: (\w+)', boot)
        return (f'{chosen.group(1)} (PREEMPT_DYNAMIC, from the boot log)' if chosen
                else 'unknown (PREEMPT_DYNAMIC; the boot log was not readable)')
    for word, model in (('PREEMPT_RT', 'PREEMPT_RT'), ('PREEMPT ', 'full')):
        if word in version + ' ':
            return f'{model} (uname -v)'
    return 'none or voluntary (uname -v names no preemption)'


def platform_facts() -> dict:
    """Return what a real-time figure of this machine depends on."""
    return {'kernel': os.uname().release, 'kernel_version': os.uname().version,
            'preemption': preemption_model(), 'cpus': os.cpu_count(),
            'steal_since_boot_s': steal_seconds()}


def describe_platform(facts: dict) -> str:
    """Return one line about :func:`platform_facts`."""
    return (f"kernel {facts['kernel']} ({facts['kernel_version']}), preemption: "
            f"{facts['preemption']}, {facts['cpus']} CPUs")


def bare_loop(seconds: float, trace: Path | None = None, stall: float = 5e-3,
              keep_periods: bool = False) -> dict:
    """
    Run the bare loop for ``seconds``; return its figures.

    Keys: ticks, late (period more than 5 ms over 1 ms), run_max (longest run of late
    ticks), period_p99_us, period_error_p99_us, period_max_ms, fifo, seconds, steal_s,
    stalls (each period over 5 ms as [start, end] on the wall clock [s]), and with
    ``keep_periods`` the periods [s] themselves. With ``trace`` (tracefs, tracing
    on), the first period over ``stall`` [s] is marked in the trace and ends the tracing
    (LOOP).
    """
    steal = steal_seconds()
    code = LOOP.format(seconds=seconds, trace=str(trace) if trace else '', stall=stall)
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          check=True)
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
    stalls, at = [], data['start'] + data['wall_offset']
    for period in data['periods']:
        if period > 5e-3:
            stalls.append([round(at, 6), round(at + period, 6)])
        at += period
    return {'ticks': len(periods), 'late': late, 'run_max': run_max, 'stalls': stalls,
            'period_p99_us': periods[p99] * 1e6 if periods else math.nan,
            'period_error_p99_us': errors[p99] * 1e6 if errors else math.nan,
            'period_max_ms': periods[-1] * 1e3 if periods else math.nan,
            'fifo': data['fifo'], 'seconds': seconds, 'steal_s': steal_seconds() - steal,
            **({'periods': data['periods']} if keep_periods else {})}


def machine_pause(start: float, end: float, stalls: list[list[float]],
                  slack: float = 2e-3) -> bool:
    """
    Return True when a bare-loop stall overlaps [start, end] [s] and is about as long.

    "About as long": at least the interval less ``slack`` (two periods of the loop). A gap
    in a node's output that the bare loop beside it shared is the machine's pause.
    """
    return any(a < end and b > start and b - a >= end - start - slack for a, b in stalls)


def describe(floor: dict) -> str:
    """Return one line about a :func:`bare_loop` result."""
    scheduling = 'SCHED_FIFO 50' if floor['fifo'] else 'normal scheduling'
    return (f"baseline, a bare 1 kHz sleep loop alone for {floor['seconds']:g} s "
            f"({scheduling}): period p99 {floor['period_p99_us']:.0f} us (|error| "
            f"{floor['period_error_p99_us']:.0f} us), {floor['late']} ticks > 5 ms late, "
            f"longest run {floor['run_max']}, steal {floor['steal_s']:.2f} s")


HOG = 'import os\nos.nice(0)\nwhile True:\n    pass\n'
"""One busy process: a CPU hog at normal scheduling, nice 0."""


def start_hogs(count: int) -> list[subprocess.Popen]:
    """Start ``count`` busy processes at nice 0 (one per core loads the machine fully)."""
    return [subprocess.Popen([sys.executable, '-c', HOG]) for _ in range(count)]


def stop_hogs(hogs: list[subprocess.Popen]) -> None:
    """Stop the processes of :func:`start_hogs`."""
    for hog in hogs:
        hog.kill()
        hog.wait()


def write_json(path: Path, report: dict) -> None:
    """Write a bench's ``report`` as JSON to ``path`` (folders made) and say where."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + '\n')
    print(f'wrote {path}')
