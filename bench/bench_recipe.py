# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The README's hand-run recipe (or the runner), started again and again: faults and lost states.

``--via recipe`` (default): the four commands are read from README.md ("The nodes one at a
time"), so the bench runs the recipe as written: recorder, trajectory publisher and
controller, then the simulator once the recorder logged ``recording`` and the controller
``output DISABLED``. Each start runs ``--duration`` seconds after the controller's autostart
enabled the output. ``--via runner``: ``orthosis_experiment --mode realtime`` for
``--duration`` seconds with the runner's defaults. A ``FAULT`` in that time is a spurious
fault (nothing was wrong but the machine). Per start it reports the fault, the
``joint_states`` stamp gaps over 10 ms in the bag (states lost or never sent), the longest,
the oldest state the controller's law used, and the longest gap as the recorder received
them. A bare 1 kHz loop runs beside it for the whole bench: a gap or fault that coincides
with a stall of that loop about as long is counted as the machine's pause, apart from the
graph's own. Target: every start without a fault and without a gap over 10 ms, pauses of
the machine aside.

    .venv/bin/python bench/bench_recipe.py [--via recipe|runner] [--starts 10]
        [--duration 60] [--hogs 2]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
from pathlib import Path
import re
import shlex
import signal
import subprocess
import sys
import tempfile
import threading

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from baseline import bare_loop  # noqa: E402, I100
from baseline import machine_pause  # noqa: E402
from baseline import start_hogs  # noqa: E402
from baseline import stop_hogs  # noqa: E402
from orthosis_ntsm.bag.reader import read_series  # noqa: E402
from orthosis_ntsm.core.controller_state import STATE_CODES  # noqa: E402
from orthosis_ntsm.core.safety import SafetyState  # noqa: E402
from orthosis_ntsm.ros.env import localhost_env  # noqa: E402

RESULTS = HERE / 'results'
"""Where the JSON goes: bench_recipe_<via>.json."""
SECTION = '## The nodes one at a time'
READY_TIMEOUT = 60.0
"""Seconds to wait for a node's start-up line (discovery, imports) before giving up."""


def recipe(readme: Path = ROOT / 'README.md') -> list[tuple[dict[str, str], list[str]]]:
    """Return the recipe's node commands: (environment prefix, argv), in README order."""
    text = readme.read_text()
    block = text[text.index(SECTION):].split('\n## ')[0]
    lines: list[str] = []
    for line in block.splitlines():
        if not line.startswith('    '):
            continue
        if lines and lines[-1].endswith('\\'):
            lines[-1] = lines[-1][:-1] + ' ' + line.strip()
        else:
            lines.append(line.strip())
    commands = []
    for line in lines:
        words = shlex.split(line)
        if not words or words[0] in ('.', 'export'):
            continue
        env = {}
        while '=' in words[0] and not words[0].startswith('-'):
            key, value = words.pop(0).split('=', 1)
            env[key] = value
        commands.append((env, words))
    return commands


class Node:
    """One recipe process, its output read line by line."""

    def __init__(self, argv: list[str], env: dict[str, str], cwd: Path) -> None:
        """Start ``argv``; its stdout and stderr are kept, merged."""
        self.name = argv[0]
        self.lines: list[str] = []
        self._changed = threading.Condition()
        self.proc = subprocess.Popen(argv, env=env, cwd=cwd, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True,
                                     start_new_session=True)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self._changed:
                self.lines.append(line.rstrip())
                self._changed.notify_all()
        with self._changed:
            self._changed.notify_all()

    def wait_for(self, pattern: str, timeout: float) -> str | None:
        """Return the first line matching ``pattern`` within ``timeout`` s, else None."""
        found: list[str] = []

        def seen() -> bool:
            found[:] = [line for line in self.lines if re.search(pattern, line)][:1]
            return bool(found) or self.proc.poll() is not None

        with self._changed:
            self._changed.wait_for(seen, timeout)
        return found[0] if found else None

    def stop(self) -> None:
        """Ctrl-C, as a person would; then SIGKILL after 10 s."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
        try:
            self.proc.wait(10.0)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


def log_stamp(line: str) -> float:
    """Return the time [s] of a ROS log line (``[LEVEL] [sec.nsec] [node]: ...``)."""
    return float(re.search(r'\[(\d+\.\d+)\]', line).group(1))


def recipe_start(index: int, duration: float, workdir: Path) -> dict:
    """Run the recipe once for ``duration`` s after autostart; return what happened."""
    env = localhost_env(os.environ, 60 + index % 30)
    env['PATH'] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    bag = workdir / f'start_{index:02d}'
    commands = recipe()
    nodes: dict[str, Node] = {}
    row: dict = {'start': index}
    try:
        for prefix, argv in commands[:-1]:
            argv = [str(bag) if word == 'runs/manual' else word for word in argv]
            nodes[argv[0]] = Node(argv, {**env, **prefix}, ROOT)
        recorder, controller = nodes['bag_recorder'], nodes['ntsm_controller']
        if recorder.wait_for(r'recording .* to ', READY_TIMEOUT) is None or \
                controller.wait_for('output DISABLED', READY_TIMEOUT) is None:
            row['error'] = 'a node did not start: ' + '; '.join(
                f'{n.name}: {n.lines[-1:] or "no output"}' for n in nodes.values())
            return row
        prefix, argv = commands[-1]
        nodes[argv[0]] = Node(argv, {**env, **prefix}, ROOT)
        enabled = controller.wait_for('autostart: enabled', READY_TIMEOUT)
        if enabled is None:
            row['error'] = 'autostart did not enable: ' + ' | '.join(controller.lines[-3:])
            return row
        started = nodes[argv[0]].wait_for('started realtime', 1.0)
        if started is not None:
            row['enabled_after_start_s'] = round(log_stamp(enabled) - log_stamp(started), 3)
        fault = controller.wait_for(r'FAULT \(', duration)
        row['fault'] = fault
        if fault is not None:
            row['fault_at'] = log_stamp(fault)
            row['fault_after_enable_s'] = round(log_stamp(fault) - log_stamp(enabled), 3)
    finally:
        for node in reversed(list(nodes.values())):
            node.stop()
    return judge_bag(row, bag, duration)


def runner_start(index: int, duration: float, workdir: Path) -> dict:
    """Run ``orthosis_experiment --mode realtime`` once; return what happened."""
    env = localhost_env(os.environ, 60 + index % 30)
    out = workdir / f'run_{index:02d}'
    argv = [str(Path(sys.executable).parent / 'orthosis_experiment'), '--scenario',
            'subject1', '--mode', 'realtime', '--duration', f'{duration:g}', '--out', str(out)]
    done = subprocess.run(argv, env=env, cwd=ROOT, capture_output=True, text=True)
    row: dict = {'start': index, 'exit': done.returncode}
    if not (out / 'bag').is_dir():
        row['error'] = 'no bag: ' + (done.stderr.strip().splitlines() or ['no output'])[-1]
        return row
    row = judge_bag(row, out / 'bag', duration)
    faulted = row.pop('first_fault_tick', None)
    log = out / 'logs' / 'ntsm_controller.log'
    lines = (log.read_text(errors='replace').splitlines() if log.is_file() else []) \
        + done.stderr.splitlines()
    said = [line for line in lines if 'FAULT (' in line or 'bag incomplete' in line]
    row['fault'] = None if faulted is None else ' | '.join(
        said[:1] or [f'FAULT in controller_state at {faulted:.3f}'])
    if said:
        row['said'] = said[:3]
    if faulted is not None:
        row['fault_at'] = faulted
    return row


def judge_bag(row: dict, bag: Path, duration: float) -> dict:
    """Add what the bag says to ``row``: joint-state gaps, state age, the first FAULT tick."""
    series = read_series(bag, ['joint_states', 'controller_state'])
    stamps = series['joint_states'].stamp
    gaps = stamps[1:] - stamps[:-1]
    if len(gaps):
        # The simulator's view: gaps between the stamps it published (its ticks).
        worst = int(gaps.argmax())
        row['stamp_gap_max_ms'] = round(float(gaps[worst]) * 1e3, 2)
        row['stamp_gap_max_at_s'] = round(float(stamps[worst] - stamps[0]), 3)
        row['stamp_gaps_over_10ms'] = int((gaps > 0.010).sum())
        row['gap_spans'] = [[float(stamps[i]), float(stamps[i + 1])]
                            for i in np.flatnonzero(gaps > 0.010)]
    state = series['controller_state']
    data = state.fields['data']
    age, tick, code = (data[:, state.labels.index(name)]
                       for name in ('state_age', 'tick_time', 'state'))
    # A FAULT once the simulator has stopped (its last state) is the shutdown's, not the run's.
    faults = np.flatnonzero((code == STATE_CODES[SafetyState.FAULT])
                            & (tick <= stamps[-1] if len(stamps) else True))
    if len(faults):
        row['first_fault_tick'] = float(tick[faults[0]])
    used = np.isfinite(age) & (code == STATE_CODES[SafetyState.ENABLED])   # while enabled
    age, tick = age[used], tick[used]
    if len(tick):
        judged = tick - tick[0] < duration     # not the shutdown, the simulator stopped first
        age, tick = age[judged], tick[judged]
    if len(age):
        # The controller's view while enabled: how old the state its law used was, tick by
        # tick, in the first 2 s enabled and after.
        early = tick - tick[0] < 2.0
        row['state_age_max_ms'] = round(float(age.max()) * 1e3, 2)
        row['state_age_max_at_s'] = round(float(tick[age.argmax()] - tick[0]), 3)
        row['state_age_p999_ms'] = round(float(np.quantile(age, 0.999)) * 1e3, 2)
        row['state_age_max_first_2s_ms'] = round(float(age[early].max()) * 1e3, 2)
        if (~early).any():
            row['state_age_max_after_2s_ms'] = round(float(age[~early].max()) * 1e3, 2)
    log = series['joint_states'].log_time / 1e9
    row['recorder_gap_max_ms'] = round(float((log[1:] - log[:-1]).max()) * 1e3, 2)
    row['joint_states'] = len(stamps)
    return row


def attribute(row: dict, stalls: list[list[float]]) -> None:
    """Split ``row``'s gaps and fault into the machine's pauses and the graph's own."""
    spans = row.pop('gap_spans', [])
    own = [(a, b) for a, b in spans if not machine_pause(a, b, stalls)]
    row['gaps_machine'], row['gaps_graph'] = len(spans) - len(own), len(own)
    if own:
        # The first few of the graph's own, each with the bare loop's longest stall near it.
        near = [max([y - x for x, y in stalls if x < b + 0.1 and y > a - 0.1], default=0.0)
                for a, b in own[:5]]
        row['own_gaps_ms'] = [[round((b - a) * 1e3, 1), round(n * 1e3, 1)]
                              for (a, b), n in zip(own[:5], near)]
    fault_at = row.pop('fault_at', None)
    row['fault_machine'] = fault_at is not None and machine_pause(
        fault_at - 0.05, fault_at, stalls, slack=0.04)   # a stall >= 10 ms in the 50 ms before


def main(argv: list[str] | None = None) -> int:
    """Run the starts; print one JSON row each and the verdict, write the JSON file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--via', choices=('recipe', 'runner'), default='recipe',
                        help="the README's hand-run recipe or orthosis_experiment")
    parser.add_argument('--starts', type=int, default=10)
    parser.add_argument('--duration', type=float, default=60.0,
                        help='seconds each start runs after autostart (default 60)')
    parser.add_argument('--hogs', type=int, default=0,
                        help='busy processes (nice 0) run beside the recipe')
    args = parser.parse_args(argv)
    hogs = start_hogs(args.hogs)
    rows = []
    floor: dict = {}
    loop = threading.Thread(target=lambda: floor.update(
        bare_loop(args.starts * (args.duration + 10.0))), daemon=True)
    with tempfile.TemporaryDirectory(prefix='bench_recipe_') as tmp:
        loop.start()
        for index in range(args.starts):
            start = recipe_start if args.via == 'recipe' else runner_start
            rows.append(start(index, args.duration, Path(tmp)))
            print(f"start {index}: fault {rows[-1].get('fault')}, "
                  f"{rows[-1].get('stamp_gaps_over_10ms')} gaps over 10 ms", flush=True)
        loop.join()
    stop_hogs(hogs)
    for row in rows:
        attribute(row, floor.get('stalls', []))
        print(json.dumps(row), flush=True)
    clean = sum(1 for row in rows if 'error' not in row and not row.get('fault'))
    whole = sum(1 for row in rows if 'error' not in row and not row.get('fault')
                and not row.get('stamp_gaps_over_10ms'))
    graph_whole = sum(1 for row in rows if 'error' not in row and not row.get('gaps_graph')
                      and (not row.get('fault') or row.get('fault_machine')))
    result = {
        'date': datetime.date.today().isoformat(),
        'commit': subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=ROOT,
                                 capture_output=True, text=True).stdout.strip(),
        'load_average': os.getloadavg(), 'starts': args.starts, 'duration': args.duration,
        'hogs': args.hogs, 'via': args.via, 'clean_starts': clean, 'whole_starts': whole,
        'whole_starts_but_machine_pauses': graph_whole,
        'target_met': graph_whole == args.starts, 'rows': rows,
        'bare_loop': {key: value for key, value in floor.items() if key != 'stalls'}}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f'bench_recipe_{args.via}.json').write_text(json.dumps(result, indent=2))
    print(f'{args.via}: {clean} of {args.starts} starts ran {args.duration:g} s without a '
          f'fault; {whole} also without a joint_states gap over 10 ms; {graph_whole} with '
          "neither but the machine's pauses (target: all): "
          f"{'met' if result['target_met'] else 'NOT met'}; bare loop beside it: "
          f"{floor.get('late', floor)} periods > 5 ms late")
    return 0


if __name__ == '__main__':
    sys.exit(main())
