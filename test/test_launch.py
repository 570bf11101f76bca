# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""The launch files compile and describe the four nodes (where launch_ros is installed)."""

import importlib.util
from pathlib import Path
import py_compile

import pytest

LAUNCH_DIR = Path(__file__).resolve().parent.parent / 'launch'
LAUNCH_FILES = sorted(LAUNCH_DIR.glob('*.launch.py'))


def test_launch_files_exist():
    assert LAUNCH_FILES, f'no launch files in {LAUNCH_DIR}'


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_compiles(path, tmp_path):
    py_compile.compile(str(path), cfile=str(tmp_path / 'out.pyc'), doraise=True)


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_describes_the_nodes(path):
    pytest.importorskip('launch_ros')
    spec = importlib.util.spec_from_file_location('launch_under_test', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    assert description.entities


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_launch_file_gives_the_nodes_the_runners_settings(mode, monkeypatch):
    # launch and launch_ros stand-ins that record what the launch file asks for, so this
    # runs where ros2 launch is not installed.
    import sys
    import types

    from orthosis_ntsm.experiment import build_parser, node_specs
    from orthosis_sim.scenario import load_scenario

    made = []
    stubs = {name: types.ModuleType(name) for name in (
        'launch', 'launch.actions', 'launch.substitutions', 'launch_ros', 'launch_ros.actions')}
    stubs['launch'].LaunchDescription = list
    stubs['launch.actions'].DeclareLaunchArgument = lambda *a, **k: None
    stubs['launch.actions'].OpaqueFunction = lambda function: function
    values = {'mode': mode, 'scenario': 'dummy', 'law': 'ntsm', 'duration': '2.0',
              'namespace': '', 'bag': ''}
    stubs['launch.substitutions'].LaunchConfiguration = lambda name: types.SimpleNamespace(
        perform=lambda _context: values[name])
    stubs['launch_ros.actions'].Node = lambda **kwargs: made.append(kwargs)
    for name, module in stubs.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('launch_stubbed',
                                                  LAUNCH_DIR / 'experiment.launch.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module._nodes(None)
    launched = {n['executable']: (n['parameters'][0], n['additional_env']) for n in made}
    args = build_parser().parse_args(['--scenario', 'dummy', '--mode', mode, '--out', 'x'])
    for spec in node_specs(args, load_scenario('dummy'), 2.0):
        parameters, env = launched[spec.name]
        assert env == spec.env, spec.name
        for flag, assignment in zip(spec.ros_args, spec.ros_args[1:]):
            if flag != '-p':
                continue
            name, value = assignment.split(':=')
            if name in parameters and name not in ('scenario', 'output'):
                assert str(parameters[name]).lower() == value.lower(), (spec.name, name)
    for name in ('recorder_lead', 'stall_timeout') if mode == 'lockstep' else ('state_timeout',):
        assert any(name in p for p, _env in launched.values()), name
