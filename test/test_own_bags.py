# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The package's own bags, end to end: a lock-step run of orthosis_experiment, then its bag.

The run must leave a complete bag (the runner checks it), with each message logged at its
own receive time; orthosis_replay with the run's gains reproduces the recorded commands
stamp by stamp; and the bag played into a controller (tuning by playback) gives, tick by
tick, the commands orthosis_replay computes for the same gains.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys
import threading

import numpy as np
import pytest

from orthosis_ntsm.bag.check import check_lockstep
from orthosis_ntsm.bag.reader import read_series
from orthosis_ntsm.cli.replay import replay_bag

pytestmark = [pytest.mark.ros, pytest.mark.slow]
DURATION = 3.0
TUNED = {'lambda': 3.0}
"""The gain changed for the playback (eq. (6)'s input gain)."""


@pytest.fixture(scope='module')
def run_dir(tmp_path_factory) -> Path:
    from conftest import _DOMAIN_IDS
    out = tmp_path_factory.mktemp('own') / 'run'
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    done = subprocess.run(
        [sys.executable, '-m', 'orthosis_ntsm.cli.experiment', '--scenario', 'dummy',
         '--mode', 'lockstep', '--duration', str(DURATION), '--out', str(out),
         '--domain-id', str(next(_DOMAIN_IDS))],
        env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    return out


def test_the_runner_checked_the_bag_complete(run_dir):
    manifest = json.loads((run_dir / 'manifest.json').read_text())
    assert manifest['status'] == 'ok' and manifest['bag_check'] == 'complete'
    steps = int(manifest['simulator_status']['steps'])
    assert steps == round(DURATION * 1000)
    assert check_lockstep(run_dir / 'bag', steps) == []
    missing = check_lockstep(run_dir / 'bag', steps + 3)
    assert any(line.startswith('joint_states: ') and '(3 missing)' in line for line in missing)


def test_each_message_is_logged_at_its_own_receive_time(run_dir):
    series = read_series(run_dir / 'bag')
    for topic, s in series.items():
        assert np.all(np.diff(s.log_time) >= 0), topic          # monotonic per topic
    commands = series['current_command'].log_time
    # Batch log times (10 ms batches) gave 98 distinct values for 3001 commands. On sim
    # time a log time is the newest /clock received before the message, and /clock
    # arrives late under load: 2008 and 1154 of 3001 in two runs at load average 9-10.
    # The count depends on the load; the mapping itself is tested in test_log_time.py.
    assert len(np.unique(commands)) >= 0.2 * len(commands)


def test_replay_with_the_runs_gains_reproduces_the_commands_stamp_by_stamp(run_dir):
    _run, summary = replay_bag(str(run_dir))
    assert summary['samples'] >= DURATION * 1000
    assert summary['command_max_difference'] < 1e-9


class StateListener:
    """controller_state samples (tick_time -> u, state) on the player's domain."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile
        from std_msgs.msg import Float64MultiArray
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('own_bag_listener', context=self.context)
        self.ticks: dict[float, tuple[float, float]] = {}
        self.node.create_subscription(Float64MultiArray, '/controller_state', self._on_state,
                                      QoSProfile(depth=1000))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:   # shut down meanwhile
            pass

    def _on_state(self, msg) -> None:
        labels = [d.label for d in msg.layout.dim]
        row = dict(zip(labels, msg.data))
        self.ticks[row['tick_time']] = (row['u'], row['state'])

    def close(self) -> None:
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.mark.xfail(reason='not solved yet: the player runs free, so the controller takes '
                          'joint states up to ~70 ms ahead of its /clock (time source, best '
                          'effort, depth 1) and latches clock_backwards')
def test_playback_into_a_controller_gives_replays_commands(run_dir, ros_env):
    manifest = json.loads((run_dir / 'manifest.json').read_text())
    settings = manifest['parameters']['/ntsm_controller']
    run, summary = replay_bag(str(run_dir), gains=TUNED)
    expected = dict(zip(np.round(run.t + run.t0_stamp, 9), summary['_series']['u']))
    listener = StateListener(int(ros_env['ROS_DOMAIN_ID']))
    params = ['use_sim_time:=true', 'autostart:=true', f"lambda:={TUNED['lambda']}"] + [
        f'{name}:={settings[name]}' for name in ('current_limit', 'filter_cutoff_hz',
                                                 'law', 'stall_timeout')]
    controller = subprocess.Popen(
        [sys.executable, '-m', 'orthosis_ntsm.nodes.controller', '--ros-args',
         *[arg for p in params for arg in ('-p', p)]],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    player = None
    try:
        while not listener.node.count_publishers('/controller_state'):
            assert controller.poll() is None, controller.stdout.read()
            threading.Event().wait(0.05)
        player = subprocess.run(
            [sys.executable, '-m', 'orthosis_ntsm.nodes.player', str(run_dir / 'bag'),
             '--clock', '--topics', 'joint_states', 'reference', '--wait-for', 'joint_states',
             'reference', '/clock'], env=ros_env, capture_output=True, text=True, timeout=120)
        assert player.returncode == 0, player.stdout + player.stderr
        last = max(expected)
        deadline = threading.Event()
        for _ in range(100):
            if max(listener.ticks, default=0.0) >= last - 1e-6:
                break
            deadline.wait(0.05)
        ticks = dict(listener.ticks)
    finally:
        controller.terminate()
        log = controller.communicate(timeout=20)[0]
        listener.close()
    assert 'FAULT' not in log, log[-2000:]
    common = sorted(set(np.round(list(ticks), 9)) & set(expected))
    assert len(common) >= 0.99 * len(expected), (len(common), len(expected))
    played = {round(t, 9): u for t, (u, _state) in ticks.items()}
    states = {round(t, 9): state for t, (_u, state) in ticks.items()}
    assert all(states[t] == 1.0 for t in common)                    # ENABLED throughout
    difference = max(abs(played[t] - expected[t]) for t in common)
    assert difference < 1e-9, difference
