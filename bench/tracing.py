# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Scheduler traces for the real-time benches: ftrace on, off, read, and what a window held.

Needs root and tracefs. :class:`Trace` switches on task switches, wake-ups, interrupts and
page faults on the CLOCK_MONOTONIC trace clock, and restores the tracer's settings after.
:func:`window` says, for a stretch of time, how busy each CPU was and which task stayed
current longest on it: the evidence bench_platform.py and bench_realtime.py --trace
print for a stall.
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import shutil
from typing import Iterable, Iterator

TRACEFS = (Path('/sys/kernel/tracing'), Path('/sys/kernel/debug/tracing'))
EVENTS = ('sched/sched_switch', 'sched/sched_wakeup', 'irq/irq_handler_entry',
          'irq/irq_handler_exit', 'irq/softirq_entry', 'irq/softirq_exit',
          'exceptions/page_fault_user', 'exceptions/page_fault_kernel')
LINE = re.compile(r'^\s*(?P<task>.+?)-(?P<pid>\d+)\s+\[(?P<cpu>\d+)\]\s+\S+\s+'
                  r'(?P<t>\d+\.\d+): (?P<event>\w+): (?P<rest>.*)$')
NEXT = re.compile(r'next_comm=(.+?) next_pid=(\d+)')


def task_name(name: str) -> str:
    """Return ``name``, with the idle task's two spellings ('<idle>', 'swapper/N') as 'idle'."""
    return 'idle' if name == '<idle>' or name.startswith('swapper/') else name


def tracefs() -> Path | None:
    """Return the writable tracefs directory, or None."""
    return next((path for path in TRACEFS
                 if os.access(path / 'tracing_on', os.W_OK)), None)


def set_events(trace: Path, on: bool) -> list[str]:
    """Switch the traced events on or off; return those this kernel has."""
    found = []
    for event in EVENTS:
        enable = trace / 'events' / event / 'enable'
        if enable.exists():
            enable.write_text('1' if on else '0')
            found.append(event)
    return found


class Trace:
    """``with Trace(root, out):`` traces the block and leaves the trace text in ``out``."""

    def __init__(self, root: Path, out: Path, buffer_kb: int | None = None) -> None:
        """Trace with tracefs at ``root`` into ``out``; ``buffer_kb`` per CPU if given."""
        self.root, self.out, self.buffer_kb = root, out, buffer_kb
        self.events: list[str] = []

    def __enter__(self) -> Trace:
        """Clear the buffer, switch the events and tracing on."""
        root = self.root
        self._clock = re.search(r'\[(\w+)\]', (root / 'trace_clock').read_text()).group(1)
        self._buffer = (root / 'buffer_size_kb').read_text().split()[0]
        if self.buffer_kb is not None:
            (root / 'buffer_size_kb').write_text(str(self.buffer_kb))
        (root / 'trace_clock').write_text('mono')
        (root / 'trace').write_text('')
        self.events = set_events(root, True)
        (root / 'tracing_on').write_text('1')
        return self

    def __exit__(self, *exc) -> None:
        """Stop, keep the trace in ``out``, restore the tracer as it was."""
        root = self.root
        (root / 'tracing_on').write_text('0')
        set_events(root, False)
        shutil.copyfile(root / 'trace', self.out)
        (root / 'trace').write_text('')
        (root / 'trace_clock').write_text(self._clock)
        (root / 'buffer_size_kb').write_text(self._buffer)


def parse(lines: Iterable[str]) -> Iterator[dict]:
    """Yield the events of trace ``lines`` as dicts (task, pid, cpu, t [s], event, rest)."""
    for line in lines:
        match = LINE.match(line)
        if match:
            event = match.groupdict()
            event['t'] = float(event['t'])
            event['cpu'] = int(event['cpu'])
            yield event


def in_windows(path: Path, windows: list[tuple[float, float]]) -> list[list[dict]]:
    """Return the events of the trace file in each (start, end) window [s, mono]."""
    found: list[list[dict]] = [[] for _ in windows]
    if not windows:
        return found
    first, last = min(w[0] for w in windows), max(w[1] for w in windows)
    with path.open(errors='replace') as stream:
        for event in parse(stream):
            t = event['t']
            if t > last:
                break
            if t < first:
                continue
            for i, (start, end) in enumerate(windows):
                if start <= t <= end:
                    found[i].append(event)
    return found


def longest_gap_ms(times: list[float], start: float, end: float) -> float:
    """Return the longest stretch [ms] in [start, end] without one of ``times`` (sorted)."""
    edges = [start, *times, end]
    return max(b - a for a, b in zip(edges, edges[1:])) * 1e3


def window(events: list[dict], start: float, end: float) -> dict:
    """
    Return what the CPUs did in [start, end]: events, silence, the task current longest.

    Keys: events (count), silent_ms (longest stretch with no event on any CPU) and per CPU
    ``cpus[n]``: events, silent_ms, and longest_current (task, ms): the task that stayed
    on the CPU longest without a switch, counted from the window's start for the task
    found current there.
    """
    cpus: dict[int, dict] = {}
    for cpu in sorted({e['cpu'] for e in events}):
        mine = [e for e in events if e['cpu'] == cpu]
        current, since, longest = task_name(mine[0]['task']), start, ('', 0.0)
        for e in mine + [{'event': 'end', 't': end}]:
            if e['event'] in ('sched_switch', 'end'):
                span = (e['t'] - since) * 1e3
                if span > longest[1]:
                    longest = (current, span)
                if e['event'] == 'sched_switch':
                    current, since = task_name(NEXT.search(e['rest']).group(1)), e['t']
        cpus[cpu] = {'events': len(mine),
                     'silent_ms': longest_gap_ms([e['t'] for e in mine], start, end),
                     'longest_current': (longest[0], round(longest[1], 3))}
    return {'events': len(events),
            'silent_ms': longest_gap_ms([e['t'] for e in events], start, end), 'cpus': cpus}
