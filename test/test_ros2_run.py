# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Build with colcon and run every executable the way `ros2 run` finds it.

`ros2 run orthosis_ntsm <exe>` asks the ament index for the package prefix (the marker
share/ament_index/resource_index/packages/orthosis_ntsm under a path of
AMENT_PREFIX_PATH) and runs <prefix>/lib/orthosis_ntsm/<exe>. The same executables must
also be on the environment's PATH after `pip install -e .` (the venv's bin/).
"""

import ast
import os
from pathlib import Path
import shutil
import subprocess
import sys

from ament_index_python.packages import get_package_prefix
import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
PACKAGE = 'orthosis_ntsm'
NOT_COPIED = ('.*', 'build', 'install', 'log', 'demo_out', '__pycache__', '*.egg-info')
HELP_TIMEOUT_S = 30.0
VENV_BIN = Path(sys.prefix) / 'bin'


def console_scripts(setup_py: Path = REPO_ROOT / 'setup.py') -> dict[str, str]:
    """Return {name: 'module:function'} from setup.py's entry_points, without running it."""
    tree = ast.parse(setup_py.read_text(encoding='utf-8'))
    constants = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(
                node.targets[0], ast.Name):
            try:
                constants[node.targets[0].id] = ast.literal_eval(node.value)
            except ValueError:
                pass

    def value_of(node: ast.expr) -> object:
        if isinstance(node, ast.Name):
            return constants[node.id]
        if isinstance(node, ast.Dict):
            return {value_of(k): value_of(v) for k, v in zip(node.keys, node.values)}
        return ast.literal_eval(node)

    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'setup':
            for keyword in node.keywords:
                if keyword.arg == 'entry_points':
                    specs = value_of(keyword.value)['console_scripts']
                    return dict(
                        tuple(part.strip() for part in spec.split('=', 1)) for spec in specs)
    raise AssertionError('setup.py has no setup(entry_points=...) call')


SCRIPTS = console_scripts()


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Build a copy of the source tree as the README does (colcon build --packages-select)."""
    work = tmp_path_factory.mktemp('colcon')
    shutil.copytree(REPO_ROOT, work / 'src' / PACKAGE,
                    ignore=shutil.ignore_patterns(*NOT_COPIED))
    colcon = VENV_BIN / 'colcon'
    assert colcon.exists(), f'colcon is not installed in {VENV_BIN}'
    env = dict(os.environ, COLCON_HOME=str(work / 'colcon_home'),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    result = subprocess.run(
        [str(colcon), '--log-base', str(work / 'log'), 'build', '--packages-select', PACKAGE,
         '--base-paths', str(work / 'src'), '--build-base', str(work / 'build'),
         '--install-base', str(work / 'install'), '--event-handlers', 'console_direct-'],
        cwd=work, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, f'colcon build failed:\n{result.stdout}\n{result.stderr}'
    return work / 'install'


@pytest.fixture(scope='module')
def install_env(colcon_install: Path) -> dict[str, str]:
    """Return the environment after `. install/setup.sh`, as a user would have it."""
    result = subprocess.run(
        ['sh', '-c', '. "$0/setup.sh" && env -0', str(colcon_install)],
        env=dict(os.environ), capture_output=True, text=True, check=True)
    return dict(entry.split('=', 1) for entry in result.stdout.split('\0') if '=' in entry)


def ros2_run_path(env: dict[str, str], package: str, executable: str) -> Path:
    """Find an executable as `ros2 run` does: ament index prefix, then lib/<package>/."""
    old = os.environ.get('AMENT_PREFIX_PATH')
    os.environ['AMENT_PREFIX_PATH'] = env['AMENT_PREFIX_PATH']
    try:
        prefix = Path(get_package_prefix(package))
    finally:
        if old is None:
            del os.environ['AMENT_PREFIX_PATH']
        else:
            os.environ['AMENT_PREFIX_PATH'] = old
    candidates = [
        path for path in (prefix / 'lib' / package).rglob(executable)
        if path.is_file() and os.access(path, os.X_OK)]
    assert len(candidates) == 1, f'{executable}: found {candidates} under {prefix}/lib/{package}'
    return candidates[0]


def test_console_scripts_parsed() -> None:
    assert SCRIPTS, 'setup.py lists no console_scripts'
    assert all(':' in target for target in SCRIPTS.values()), SCRIPTS


def test_colcon_install_layout(colcon_install: Path, install_env: dict[str, str]) -> None:
    entry_points = next((colcon_install / PACKAGE / 'lib').glob(
        'python3*/site-packages/orthosis_ntsm-*.egg-info/entry_points.txt'))
    names = {line.split('=')[0].strip() for line in entry_points.read_text().splitlines()
             if '=' in line}
    assert names == set(SCRIPTS), 'setup.py parsing disagrees with setuptools'
    prefix = colcon_install / PACKAGE
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
    assert marker.is_file()
    assert (prefix / 'share' / PACKAGE / 'package.xml').is_file()
    for pattern in ('config/*.yaml', 'config/scenarios/*.yaml', 'launch/*.py', 'msg_docs/*.md'):
        for source in REPO_ROOT.glob(pattern):
            installed = prefix / 'share' / PACKAGE / source.relative_to(REPO_ROOT)
            assert installed.is_file(), f'{source.relative_to(REPO_ROOT)} is not installed'
    first = ros2_run_path(install_env, PACKAGE, next(iter(SCRIPTS)))
    assert first.parent == prefix / 'lib' / PACKAGE


def test_colcon_install_imports_installed_copy(install_env: dict[str, str],
                                               colcon_install: Path) -> None:
    result = subprocess.run(
        [sys.executable, '-c',
         'import orthosis_ntsm, orthosis_sim; print(orthosis_ntsm.__file__); '
         'print(orthosis_sim.__file__)'],
        env=install_env, cwd=colcon_install, capture_output=True, text=True,
        timeout=HELP_TIMEOUT_S)
    assert result.returncode == 0, result.stderr
    for line in result.stdout.split():
        assert Path(line).is_relative_to(colcon_install), line


@pytest.mark.parametrize('executable', sorted(SCRIPTS))
def test_ros2_run_help(executable: str, install_env: dict[str, str],
                       ros_env: dict[str, str]) -> None:
    path = ros2_run_path(install_env, PACKAGE, executable)
    shebang = path.read_text(encoding='utf-8').splitlines()[0]
    interpreter = Path(shebang[2:].split()[0])
    assert shebang.startswith('#!') and interpreter.parent == VENV_BIN, (
        f'{path} should run with the venv python {VENV_BIN}/python, has {shebang!r}')
    env = dict(install_env, ROS_DOMAIN_ID=ros_env['ROS_DOMAIN_ID'],
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    result = subprocess.run([str(path), '--help'], env=env, cwd=path.parent,
                            capture_output=True, text=True, timeout=HELP_TIMEOUT_S,
                            stdin=subprocess.DEVNULL)
    assert result.returncode == 0, f'{executable} --help failed:\n{result.stderr}'
    assert 'usage:' in result.stdout.lower(), result.stdout


@pytest.mark.parametrize('executable', sorted(SCRIPTS))
def test_pip_editable_script_on_path(executable: str, ros_env: dict[str, str]) -> None:
    found = shutil.which(executable, path=str(VENV_BIN))
    assert found is not None, (
        f'{executable} is not in {VENV_BIN}: run `pip install -e . --no-deps` (make does)')
    result = subprocess.run([found, '--help'], env=ros_env, capture_output=True, text=True,
                            timeout=HELP_TIMEOUT_S, stdin=subprocess.DEVNULL)
    assert result.returncode == 0, f'{executable} --help failed:\n{result.stderr}'
    assert 'usage:' in result.stdout.lower(), result.stdout
