# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""orthosis_experiment end to end: a short lock-step run, a node that dies, bad input."""

import json
import os
from pathlib import Path
import select
import signal
import subprocess
import sys
import time

from orthosis_ntsm.cli.experiment import parse_param
import pytest
from ros_helpers import group_gone

pytestmark = [pytest.mark.ros, pytest.mark.slow]
RUN_TIMEOUT = 120.0
MANIFEST_FIELDS = ('scenario', 'mode', 'duration', 'controller', 'sensing', 'parameters',
                   'version',
                   'git_describe', 'domain_id', 'start_time', 'end_time', 'exit_codes',
                   'status', 'nodes', 'orphans')
NODES = ('orthosis_sim', 'ntsm_controller', 'trajectory_publisher', 'bag_recorder')


def runner(out: Path, env: dict, *extra: str) -> list[str]:
    return [sys.executable, '-m', 'orthosis_ntsm.cli.experiment', '--scenario', 'dummy',
            '--mode', 'lockstep', '--out', str(out), '--domain-id', env['ROS_DOMAIN_ID'],
            *extra]


def test_parse_param_routes_to_nodes():
    assert parse_param('kp:=3') == ('controller', 'kp', '3')
    assert parse_param('sim.command_timeout:=0.1') == ('sim', 'command_timeout', '0.1')
    assert parse_param('trajectory_publisher.mean:=0.8') == ('trajectory', 'mean', '0.8')


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_rt_priority_goes_to_the_loop_nodes_and_the_trajectory_publisher(tmp_path, mode):
    # The trajectory publisher too, in real time as well: the controller faults on a
    # reference older than 100 ms, which a publisher at normal scheduling beside CPU hogs
    # was starved of.
    from orthosis_ntsm.cli.experiment import build_parser
    from orthosis_ntsm.cli.experiment import node_specs
    from orthosis_sim.scenario import load_scenario

    def prioritised(*extra):
        args = build_parser().parse_args(
            ['--scenario', 'dummy', '--mode', mode, '--out', str(tmp_path), *extra])
        specs = node_specs(args, load_scenario('dummy'), 1.0)
        return {spec.key: spec.env.get('ORTHOSIS_RT_PRIORITY') for spec in specs}

    assert prioritised() == {'recorder': '40', 'sim': '50', 'controller': '50',
                             'trajectory': '50'}
    assert prioritised('--rt-priority', '5')['recorder'] is None
    assert set(prioritised('--rt-priority', '0').values()) == {None}


def test_ideal_sensing_reaches_simulator_and_controller_and_the_manifest(tmp_path):
    from orthosis_ntsm.bag.manifest import sensing_of
    from orthosis_ntsm.cli.experiment import build_parser
    from orthosis_ntsm.cli.experiment import node_specs
    from orthosis_sim.scenario import load_scenario

    def params(scenario, *extra):
        args = build_parser().parse_args(
            ['--scenario', 'dummy', '--out', str(tmp_path), *extra])
        return {spec.key: spec.ros_args for spec in node_specs(args, scenario, 1.0)}, args

    dummy = load_scenario('dummy')
    default, args = params(dummy)
    assert not any(a.startswith(('ideal_sensing:=', 'estimate_velocity:='))
                   for spec in default.values() for a in spec)
    assert sensing_of(dummy, args.param)['controller_velocity'] == 'kalman'
    assert sensing_of(dummy, args.param)['placement'] == 'joint'
    ideal, args = params(dummy.with_ideal_sensing(), '--ideal-sensing')
    assert 'ideal_sensing:=true' in ideal['sim']
    assert 'estimate_velocity:=false' in ideal['controller']
    assert sensing_of(dummy.with_ideal_sensing(), args.param) == {
        'sensing': 'ideal', 'position': 'exact', 'velocity': 'exact',
        'controller_velocity': 'joint_states'}
    _, args = params(dummy, '--param', 'controller.velocity_estimator:=levant')
    assert sensing_of(dummy, args.param)['controller_velocity'] == 'levant'


def test_cpu_affinity_goes_to_the_named_nodes_only(tmp_path):
    from orthosis_ntsm.cli.experiment import build_parser
    from orthosis_ntsm.cli.experiment import node_specs
    from orthosis_sim.scenario import load_scenario

    args = build_parser().parse_args(
        ['--scenario', 'dummy', '--mode', 'realtime', '--out', str(tmp_path),
         '--cpu-affinity', 'controller:1', '--cpu-affinity', 'orthosis_sim:0-1'])
    specs = node_specs(args, load_scenario('dummy'), 1.0)
    assert {spec.key: spec.env.get('ORTHOSIS_CPU_AFFINITY') for spec in specs} == {
        'recorder': None, 'sim': '0-1', 'controller': '1', 'trajectory': None}


@pytest.mark.parametrize('text,fault', [('controller', 'expected node:cpus'),
                                        ('pump:1', "unknown node 'pump'"),
                                        ('sim:1-', "'1-' is not a CPU")])
def test_a_bad_cpu_affinity_is_refused_naming_the_fault(text, fault, capsys):
    from orthosis_ntsm.cli.experiment import build_parser

    with pytest.raises(SystemExit) as stop:
        build_parser().parse_args(['--out', 'x', '--cpu-affinity', text])
    assert stop.value.code == 2 and fault in capsys.readouterr().err


def test_short_lockstep_run_leaves_bag_and_manifest(tmp_path, ros_env):
    from orthosis_ntsm.bag.reader import bag_info

    out = tmp_path / 'run'
    cpu = max(os.sched_getaffinity(0))
    done = subprocess.run(runner(out, ros_env, '--duration', '2', '--cpu-affinity',
                                 f'recorder:{cpu}'), env=ros_env,
                          capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'metrics:' in done.stdout and 't = 1 s / 2 s' in done.stdout
    # The metrics the runner prints are orthosis_score's for the run (one scorer).
    from orthosis_ntsm.analysis.score import score_bag
    scores = score_bag(out)[1]
    assert (f"max |e| = {scores['max_error']:.4f} rad, RMS e = {scores['rms_error']:.4f} rad, "
            f"RMS current = {scores['rms_current']:.3f} A") in done.stdout
    manifest = json.loads((out / 'manifest.json').read_text())
    for name in MANIFEST_FIELDS:
        assert name in manifest, name
    assert manifest['rt_priority'] == 50 and manifest['cpu_affinity'] == {'recorder': str(cpu)}
    assert f'running on CPUs [{cpu}]' in (out / 'logs' / 'bag_recorder.log').read_text()
    assert 'running on CPUs' not in (out / 'logs' / 'ntsm_controller.log').read_text()
    assert manifest['status'] == 'ok' and manifest['mode'] == 'lockstep'
    assert manifest['scenario']['name'] == 'dummy'
    assert 'name: dummy' in manifest['scenario']['content']
    assert manifest['domain_id'] == int(ros_env['ROS_DOMAIN_ID'])
    assert set(manifest['exit_codes']) == set(NODES)
    assert all(code == 0 for code in manifest['exit_codes'].values())
    params = manifest['parameters']
    assert set(params) == {f'/{n}' for n in NODES}
    assert params['/ntsm_controller']['autostart'] is False    # the runner activates it
    assert params['/ntsm_controller']['use_sim_time'] is True
    assert params['/orthosis_sim']['duration'] == 2.0
    assert params['/trajectory_publisher']['time_origin'] == 1.0
    status = manifest['simulator_status']      # the simulator's last /diagnostics report
    assert status['phase'] == 'finished' and status['steps'] == '2000'
    assert int(status['recorder_waits']) >= 0
    assert manifest['orphans'] == []
    assert all(group_gone(n['pid']) for n in manifest['nodes'].values())
    # Each node's parameters as a params file, for --params-file (tuning by playback).
    import yaml
    for name in NODES:
        saved = yaml.safe_load((out / 'params' / f'{name}.yaml').read_text())
        assert saved['/**']['ros__parameters']['use_sim_time'] is (name != 'orthosis_sim')
    saved = yaml.safe_load((out / 'params' / 'ntsm_controller.yaml').read_text())
    assert saved['/**']['ros__parameters']['stall_timeout'] == 2.0
    assert saved['/**']['ros__parameters']['lambda'] == params['/ntsm_controller']['lambda']
    info = bag_info(out / 'bag')
    assert info.complete
    # 2 s at 1 kHz: the controller's commands, one per control period.
    assert 1990 <= info.counts['/current_command'] <= 2010


def test_node_death_names_node_keeps_bag_no_orphans(tmp_path, ros_env):
    out = tmp_path / 'run'
    proc = subprocess.Popen(runner(out, ros_env, '--duration', '30'), env=ros_env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    sim_pid = None
    try:
        for line in proc.stdout:
            lines.append(line)
            if 'started orthosis_sim pid' in line:
                sim_pid = int(line.split(' pid ')[1].split()[0])
            if 'activated /orthosis_sim: started lockstep' in line:
                os.kill(sim_pid, signal.SIGKILL)
                break
        rest, _ = proc.communicate(timeout=RUN_TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = ''.join(lines) + rest
    assert proc.returncode == 1, text
    assert f'node orthosis_sim (pid {sim_pid}) died' in text
    manifest = json.loads((out / 'manifest.json').read_text())
    assert manifest['status'] == 'failed' and manifest['died'] == ['orthosis_sim']
    assert manifest['exit_codes']['orthosis_sim'] == -signal.SIGKILL
    assert manifest['exit_codes']['bag_recorder'] == 0
    assert (out / 'bag' / 'metadata.yaml').is_file()
    assert all(group_gone(n['pid']) for n in manifest['nodes'].values())


def wait_exits(pids: dict[str, int], timeout: float) -> list[str]:
    """Wait on the processes' pidfds until all exited; return the names still running."""
    fds = {os.pidfd_open(pid): name for name, pid in pids.items()}
    end = time.monotonic() + timeout
    try:
        while fds and time.monotonic() < end:
            ready, _, _ = select.select(list(fds), [], [], end - time.monotonic())
            for fd in ready:
                os.close(fd)
                del fds[fd]
        return sorted(fds.values())
    finally:
        for fd in fds:
            os.close(fd)


def test_killed_runner_stops_its_nodes_and_the_bag_is_closed(tmp_path, ros_env):
    # SIGKILL leaves the runner no chance to stop anything: the nodes stop themselves
    # (SIGINT on the runner's death), and the recorder still closes its bag.
    out = tmp_path / 'run'
    proc = subprocess.Popen(runner(out, ros_env, '--duration', '30'), env=ros_env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    pids = {}
    try:
        for line in proc.stdout:
            words = line.split()
            if 'started' in words and 'pid' in words:
                pids[words[words.index('started') + 1]] = int(words[words.index('pid') + 1])
            if 'activated /orthosis_sim: started lockstep' in line:
                break
        assert set(pids) == set(NODES), pids
        proc.kill()
        proc.wait(timeout=10)
        alive = wait_exits(pids, RUN_TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid in pids.values():
            if not group_gone(pid):
                os.killpg(pid, signal.SIGKILL)
    assert not alive, f'still running after the runner was killed: {alive}'
    assert (out / 'bag' / 'metadata.yaml').is_file()


def test_node_failing_at_start_is_named(tmp_path, ros_env):
    out = tmp_path / 'run'
    done = subprocess.run(
        runner(out, ros_env, '--duration', '1', '--param', 'sim.scenario:=no_such_scenario'),
        env=ros_env, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert done.returncode == 1
    assert 'node orthosis_sim' in done.stdout and 'no_such_scenario' in done.stdout
    manifest = json.loads((out / 'manifest.json').read_text())
    assert all(group_gone(n['pid']) for n in manifest['nodes'].values())


def test_unknown_scenario_fails_before_starting_anything(tmp_path, ros_env):
    out = tmp_path / 'run'
    cmd = runner(out, ros_env, '--duration', '1')
    cmd[cmd.index('dummy')] = 'no_such_scenario'
    done = subprocess.run(cmd, env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert 'no_such_scenario' in done.stderr
    assert not out.exists()


def test_lockstep_stops_only_once_the_recorder_has_the_last_step(ros_env, tmp_path):
    # The simulator may finish up to recorder_lead (80 ms) ahead of the recorder; stopping
    # the nodes then lost the bag's last commands (960 of 1000). The runner waits for
    # recorder_progress to reach the last step first.
    import argparse

    from orthosis_ntsm.runner.graph import RunnerNode
    from orthosis_ntsm.runner.session import recorded_through
    from orthosis_ntsm.runner.session import Session
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.time import Time
    from rosgraph_msgs.msg import Clock

    assert not recorded_through(None, 5) and not recorded_through(4, 5)
    assert recorded_through(5, 5)
    # joint_states(t) goes out before /clock(t): its last message may be logged a period
    # early, and the flush at the stop brings that one in.
    assert recorded_through(4, 5, 1) and not recorded_through(3, 5, 1)
    lines: list[str] = []
    session = Session(argparse.Namespace(mode='lockstep', namespace=''), [], {}, tmp_path,
                      1.0, lines.append, period=0.001)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    executor = SingleThreadedExecutor(context=context)
    try:
        session.node = RunnerNode(context=context)
        session._alarm = session.node.create_guard_condition(session._on_alarm)
        recorder = rclpy.create_node('recorder_stand_in', context=context)
        progress = recorder.create_publisher(Clock, 'recorder_progress', 1)
        executor.add_node(session.node)
        executor.add_node(recorder)
        session.node.follow_progress('/recorder_progress', session._on_progress)
        last_ns = 2_000_000_000
        session._status = {'time_ns': str(last_ns), 'phase': 'finished'}
        deadline = time.monotonic() + 10.0
        while progress.get_subscription_count() == 0:
            assert time.monotonic() < deadline, 'no reader of recorder_progress'
            executor.spin_once(timeout_sec=0.05)
        progress.publish(Clock(clock=Time(nanoseconds=last_ns - 40_000_000).to_msg()))
        assert session._wait_recorded(executor, timeout=1.0) is False
        assert 't = 1.960 s' in lines[-1] and 'last step at t = 2.000 s' in lines[-1]
        progress.publish(Clock(clock=Time(nanoseconds=last_ns).to_msg()))
        assert session._wait_recorded(executor, timeout=10.0) is True
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def _refused(argv: list[str], tmp_path: Path, capsys) -> str:
    """Run orthosis_experiment's main on ``argv``; return its one stderr line (exit 2)."""
    from orthosis_ntsm.cli.experiment import main

    out = tmp_path / 'run'
    try:
        code = main(['--scenario', 'dummy', '--out', str(out), *argv])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, (code, err)
    assert not (out / 'logs').exists()                     # nothing started
    return err[0]


@pytest.mark.parametrize('argv,needle', [
    (['--param', 'controller.max_reference_velocity:=5.0'], 'max_reference_velocity'),
    (['--param', 'controller.use_sim_time:=false'], 'controller.use_sim_time:=false'),
    (['--param', 'trajectory.use_sim_time:=false'], 'trajectory.use_sim_time:=false'),
    (['--param', 'sim.mode:=realtime'], 'sim.mode:=realtime contradicts --mode lockstep'),
    (['--mode', 'realtime', '--param', 'recorder.use_sim_time:=true'],
     'recorder.use_sim_time:=true'),
    (['--param', 'controller.rate_hz:=1'], 'controller.rate_hz:=1 in lock-step'),
    (['--param', 'sim.joint_name:=left_knee'], "sim.joint_name 'left_knee'"),
    (['--param', 'controller.autostart:=true'], 'controller.autostart:=true'),
    (['--param', 'sim.autostart:=true'], 'sim.autostart:=true'),
    (['--param', 'nosuch.lambda:=3'], "unknown node 'nosuch'"),
    (['--legs', 'left', 'left'], '--legs must be distinct names'),
    (['--legs', 'left', '2nd'], 'got left 2nd'),
    (['--legs', 'left/knee'], 'got left/knee'),
    (['--compare', '--legs', 'left', 'right'], 'not be given with --compare'),
])
def test_a_run_that_could_not_run_is_refused_before_any_node_starts(
        argv, needle, tmp_path, capsys):
    line = _refused(argv, tmp_path, capsys)
    assert line.startswith('orthosis_experiment: error:') and needle in line, line


def test_the_users_domain_and_discovery_range_are_kept_and_said():
    from orthosis_ntsm.cli.experiment import ros_environment
    from orthosis_ntsm.ros.env import FASTDDS_PROFILE

    env, domain, where = ros_environment(
        {'ROS_DOMAIN_ID': '42', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
         'ROS_STATIC_PEERS': '10.0.0.2'}, None)
    assert domain == 42 and env['ROS_DOMAIN_ID'] == '42'
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    assert env['ROS_STATIC_PEERS'] == '10.0.0.2'
    assert 'FASTRTPS_DEFAULT_PROFILES_FILE' not in env      # 127.0.0.1 would cut SUBNET off
    assert 'ROS_DOMAIN_ID=42 (kept from the environment)' in where
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (kept from the environment)' in where
    env, domain, where = ros_environment({'ROS_DOMAIN_ID': '42'}, 7)
    assert domain == 7 and '(--domain-id)' in where and 'LOCALHOST' in where
    env, domain, where = ros_environment({}, None)
    assert 1 <= domain <= 100 and '(fresh)' in where
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(FASTDDS_PROFILE)


def test_a_runs_params_file_starts_a_controller_with_the_runs_settings(tmp_path, ros_env):
    from orthosis_ntsm.cli.experiment import write_params_files
    from ros_helpers import controller_values_from

    run = {'/ns/ntsm_controller': {'lambda': 2.5, 'law': 'ntsm', 'use_sim_time': True,
                                   'stall_timeout': 2.0, 'autostart': True,
                                   'qos_overrides./parameter_events.publisher.depth': 1000,
                                   'qos_overrides./ns/joint_states.subscription.reliability':
                                       'best_effort',
                                   'start_type_description_service': True}}
    path, = write_params_files(tmp_path / 'params', run)
    assert path.name == 'ntsm_controller.yaml'
    text = path.read_text()
    assert 'parameter_events' not in text and 'start_type_description' not in text
    assert 'qos_overrides./ns/joint_states.subscription.reliability: best_effort' in text
    values = controller_values_from(path, int(ros_env['ROS_DOMAIN_ID']))
    assert values['lambda'] == 2.5 and values['stall_timeout'] == 2.0
    assert values['autostart'] is True
