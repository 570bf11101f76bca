# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Two legs in one graph: ``orthosis_experiment --legs left right``.

In lock-step the left leg's simulator owns /clock and moves it only once both legs have
reached the same state time (orthosis_sim.stepping.SharedClock); the right one publishes
none. Each leg then steps exactly as a single-leg run does, so its current_command sequence
equals that of a single-leg run of the same scenario bit for bit, one bag holds both legs,
and ``orthosis_score --namespace /rehab/LEG`` scores each leg as the single run scores.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

DURATION = 1.5
RUN_TIMEOUT = 180.0


def _args(tmp_path, *extra):
    from orthosis_ntsm.cli.experiment import build_parser

    return build_parser().parse_args(
        ['--scenario', 'dummy', '--out', str(tmp_path), '--legs', 'left', 'right', *extra])


def test_leg_specs_put_each_leg_under_its_namespace_and_one_clock_owner(tmp_path):
    from orthosis_ntsm.cli.experiment import leg_specs
    from orthosis_ntsm.cli.experiment import node_params
    from orthosis_sim.scenario import load_scenario

    args = _args(tmp_path)
    specs = {spec.key: spec.ros_args for spec in
             leg_specs(args, node_params(args, load_scenario('dummy'), 1.0))}
    assert sorted(specs) == ['left/controller', 'left/sim', 'left/trajectory', 'recorder',
                             'right/controller', 'right/sim', 'right/trajectory']
    for leg in ('left', 'right'):
        for key in ('sim', 'controller', 'trajectory'):
            assert specs[f'{leg}/{key}'][:2] == ['-r', f'__ns:=/rehab/{leg}']
        assert 'recorder_progress:=/rehab/recorder_progress' in specs[f'{leg}/sim']
        # Several legs: each controller ticks on the shared /clock, not its own stamps.
        assert 'tick_source:=clock' in specs[f'{leg}/controller']
        assert 'tick_source:=joint_states' not in specs[f'{leg}/controller']
    assert 'clock_peers:=/rehab/right/joint_states' in specs['left/sim']
    assert 'publish_clock:=false' in specs['right/sim']
    assert not any(arg.startswith('clock_peers') for arg in specs['right/sim'])
    recorder = specs['recorder']
    assert recorder[:2] == ['-r', '__ns:=/rehab']
    topics = next(arg for arg in recorder if arg.startswith('topics:='))
    assert 'left/joint_states' in topics and 'right/current_command' in topics
    assert '/clock' in topics


def test_leg_specs_refuse_a_leg_named_twice(tmp_path):
    from orthosis_ntsm.cli.experiment import leg_specs
    from orthosis_ntsm.cli.experiment import node_params
    from orthosis_ntsm.errors import OrthosisError
    from orthosis_sim.scenario import load_scenario

    args = _args(tmp_path)
    args.legs = ['left', 'left']
    with pytest.raises(OrthosisError, match='distinct'):
        leg_specs(args, node_params(args, load_scenario('dummy'), 1.0))


def test_legs_links_wait_for_the_clock_owner_to_read_the_other_leg():
    from orthosis_ntsm.runner.graph import Link
    from orthosis_ntsm.runner.session import legs_links

    links = legs_links('rehab', ['left', 'right'], lockstep=True)
    owner = '/rehab/left/orthosis_sim'
    assert Link('/rehab/right/joint_states', '/rehab/right/orthosis_sim', owner) in links
    assert Link('/clock', owner, '/rehab/right/ntsm_controller') in links
    assert Link('/clock', owner, '/rehab/right/trajectory_publisher') in links
    assert Link('/clock', owner, '/rehab/bag_recorder') in links
    assert not any(link.topic == '/clock' and link.publisher != owner for link in links)
    assert Link('/rehab/right/current_command', '/rehab/right/ntsm_controller',
                '/rehab/bag_recorder') in links


def _run(out, env, *extra, gaps_allowed=False):
    cmd = [sys.executable, '-m', 'orthosis_ntsm.cli.experiment', '--scenario', 'dummy',
           '--duration', str(DURATION), '--out', str(out), '--domain-id',
           env['ROS_DOMAIN_ID'], '--rt-priority', '0', *extra]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    # Real time on a loaded machine: a stall may leave a gap in a bag ("bag incomplete",
    # exit 1) with every node healthy; the rate is a bench figure, the recording is judged.
    manifest = json.loads((out / 'manifest.json').read_text())
    lossy = (gaps_allowed and done.returncode == 1 and 'bag incomplete' in done.stdout
             and not manifest.get('died') and not any(manifest['exit_codes'].values()))
    assert done.returncode == 0 or lossy, done.stdout + done.stderr
    return done.stdout


def _commands(bag, namespace=''):
    from orthosis_ntsm.bag.reader import read_series

    data = read_series(bag, ['current_command'], namespace=namespace)['current_command']
    steps = round(DURATION * 1000)
    assert len(data.fields['data']) >= steps
    return data.fields['data'][:steps]


def _score(out, *extra):
    done = subprocess.run([sys.executable, '-m', 'orthosis_ntsm.cli.score', str(out), '--json',
                           *extra], capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert done.returncode == 0, done.stdout + done.stderr
    return json.loads(done.stdout)


@pytest.mark.ros
@pytest.mark.slow
def test_two_legs_in_lockstep_equal_single_leg_runs_bit_for_bit(tmp_path, ros_env):
    single, both = tmp_path / 'single', tmp_path / 'both'
    _run(single, ros_env)
    log = _run(both, ros_env, '--legs', 'left', 'right')
    assert 'bag complete for /rehab/left' in log and 'bag complete for /rehab/right' in log
    alone = _commands(single / 'bag')
    assert np.any(alone != 0.0)
    for leg in ('left', 'right'):
        assert np.array_equal(_commands(both / 'bag', f'/rehab/{leg}'), alone), leg
    want = _score(single)
    for leg in ('left', 'right'):
        got = _score(both, '--namespace', f'/rehab/{leg}')
        for name in ('max_error', 'rms_error', 'rms_current', 'peak_current'):
            assert got[name] == want[name], (leg, name)
    assert (both / 'params' / 'left_orthosis_sim.yaml').is_file()
    assert (both / 'params' / 'right_ntsm_controller.yaml').is_file()


@pytest.mark.ros
@pytest.mark.slow
def test_two_legs_in_real_time_record_both_legs(tmp_path, ros_env):
    out = tmp_path / 'rt'
    log = _run(out, ros_env, '--legs', 'left', 'right', '--mode', 'realtime',
               gaps_allowed=True)
    for leg in ('left', 'right'):
        assert (f'bag complete for /rehab/{leg}' in log
                or f'bag incomplete: /rehab/{leg}: joint_states: ' in log), log
    for leg in ('left', 'right'):
        scores = _score(out, '--namespace', f'/rehab/{leg}')
        assert scores['rms_current'] > 0.0, leg
