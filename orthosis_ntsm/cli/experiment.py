# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
``orthosis_experiment``: run the four-node graph on a scenario and leave a bag behind.

It starts ``orthosis_sim``, ``ntsm_controller``, ``trajectory_publisher`` and
``bag_recorder`` (writing ``DIR/bag``) as separate OS processes, each in its own process
group, on the user's ``ROS_DOMAIN_ID`` and discovery range when set (else a fresh domain
and LOCALHOST discovery). A run its nodes would refuse, or that could not run, is refused
before any node starts (``cli.param_check.check_run``). It configures the two lifecycle
nodes (simulator and controller), waits for the graph to connect (on graph events, see
:mod:`orthosis_ntsm.runner.graph`), activates the simulator and then the controller, runs
for the duration (lock-step: until the simulator's /diagnostics status says it reached
``duration`` and ``recorder_progress`` has the last step; real time: wall seconds), reads
every node's parameters from the live nodes, deactivates and shuts down the controller and
the simulator, stops the nodes (SIGINT, then SIGTERM, then SIGKILL; the recorder last, so
the bag is complete), and writes ``DIR/manifest.json``. A node that dies ends the run: the
runner names it, tears the rest down, keeps the bag and exits 1. Ctrl-C (or SIGTERM) stops
the nodes in order, keeps the bag, and exits 0 with the manifest's status ``interrupted``.
"""

from __future__ import annotations

import argparse
import datetime
import os
from pathlib import Path
import random
import re
import sys
from typing import Callable, Mapping, Sequence

from orthosis_ntsm.bag import manifest as runner_manifest
from orthosis_ntsm.cli.common import run_tool
from orthosis_ntsm.cli.param_check import check_run
from orthosis_ntsm.core.command import COMMAND_INTERFACES
from orthosis_ntsm.core.command import COMMAND_MESSAGES
from orthosis_ntsm.core.command import COMMAND_PARAMETERS
from orthosis_ntsm.core.command import CommandForm
from orthosis_ntsm.core.params import LAWS
from orthosis_ntsm.core.params import QOS_OVERRIDABLE
from orthosis_ntsm.core.params import QOS_OVERRIDES
from orthosis_ntsm.core.params import SIM_MODES
from orthosis_ntsm.core.topics import CLOCK
from orthosis_ntsm.core.topics import CONTRACT
from orthosis_ntsm.core.topics import CONTROLLER_NODE
from orthosis_ntsm.core.topics import JOINT_STATES
from orthosis_ntsm.core.topics import RECORDER_NODE
from orthosis_ntsm.core.topics import RECORDER_PROGRESS
from orthosis_ntsm.core.topics import SIM_NODE
from orthosis_ntsm.core.topics import TRAJECTORY_NODE
from orthosis_ntsm.errors import OrthosisError
from orthosis_ntsm.ros.env import CPU_AFFINITY_VARIABLE
from orthosis_ntsm.ros.env import localhost_env
from orthosis_ntsm.ros.env import parse_cpu_list
from orthosis_ntsm.ros.env import PROFILE_VARIABLE
from orthosis_ntsm.ros.env import RANGE_VARIABLE
from orthosis_ntsm.ros.env import RT_PRIORITY_VARIABLE
from orthosis_ntsm.runner.procs import NodeSpec

TIME_ORIGIN = 1.0
"""Sim time of the start in lock-step [s] (doc/lockstep.md)."""

NODE_KEYS = {
    'sim': (SIM_NODE, 'orthosis_ntsm.nodes.simulator'),
    'controller': (CONTROLLER_NODE, 'orthosis_ntsm.nodes.controller'),
    'trajectory': (TRAJECTORY_NODE, 'orthosis_ntsm.nodes.trajectory'),
    'recorder': (RECORDER_NODE, 'orthosis_ntsm.nodes.recorder'),
}
"""Node key -> (executable = node name, module with main())."""

RECORDER_OUTPUT = 'output'

LEGS_NAMESPACE = 'rehab'
"""The namespace of a run with ``--legs`` when ``--namespace`` is not given."""
"""The recorder's parameter naming the bag folder."""

CONTROLLER_STALL_TIMEOUT = 2.0
"""
Lock-step: the controller's wall-clock stall watchdog [s].

Its default (30 ms) suits a graph at real-time speed. A lock-step graph of Python processes
may pause longer (scheduling, garbage collection), and a latched FAULT would zero the rest
of the run; the simulator's ``stall_timeout`` recovers lost messages and the runner sees a
dead simulator at once. Override with ``--param controller.stall_timeout:=S``.
"""

CONTROLLER_STATE_TIMEOUT = 0.03
"""
Real time: the controller's state watchdog [s].

Its default (10 ms, ten periods) suits a lone controller; four Python nodes at 1 kHz sharing
a few cores sometimes see the simulator's states 10-30 ms apart. 30 ms still gives 0 A
within 50 ms of a dead simulator (test/test_fault_injection.py uses the same value).
Override with ``--param controller.state_timeout:=S``.
"""

REFERENCE_RATE_HZ = 100.0
"""
The trajectory's publishing rate [Hz] in the runner's graph (the node's own default is 1 kHz).

The controller evaluates the newest setpoint at its tick time by its Taylor terms, so 10 ms
between setpoints costs, for the paper's sinusoid (A = pi/6, omega = 1 rad/s), at most
A omega^3 h^3 / 6 = 9e-8 rad in theta_d, 2.6e-5 rad/s in theta_d_dot and 5e-3 rad/s^2 in
theta_d_ddot. It saves 900 messages a second to the controller and the recorder, and the
graph is bound by the cost of a message. Lock-step stays deterministic, and
``closed_loop.simulate(..., reference_rate_hz=REFERENCE_RATE_HZ)`` models the same graph.
Override with ``--param trajectory.rate_hz:=1000``.
"""

TRAJECTORY_LEAD = 0.1
"""
Lock-step: the trajectory publisher's ``lead`` [s], how far ahead of /clock it publishes.

It takes /clock in 10 ms batches of wall time, in which a run at 2-3x real time moves
20-30 ms of sim time; ten setpoints ahead keep the controller from waiting for one. The
setpoints are those of a run without the lead, so the numbers do not change.
"""

RECORDER_LEAD = 0.25
"""
Lock-step: the simulator's ``recorder_lead`` [s], so the recorder never loses a message.

The lock-step loop's writers keep the last 1000 samples (ros.qos.LOCKSTEP_DEPTH); a recorder
that falls further behind loses the oldest. The simulator holds a command while it is more
than 250 ms of sim time ahead of the recorder's ``recorder_progress`` (its slowest per-step
topic): a quarter of that depth. At 2-3x real time a 10 ms batch of the recorder is 20-30 ms
of sim time, and its progress reaches the simulator a batch or two later; with 80 ms the
simulator held for it 10-40 times in 10 s, with 250 ms 0-3 times (bench_lockstep.py).
"""

DEFAULT_RT_PRIORITY = 50
"""
SCHED_FIFO priority of the control loop's nodes (ros2_control's default for its loop).

The simulator and the controller: at normal scheduling their ticks wait behind every other
process (several times more ticks > 5 ms late, latency p99 above 2 ms). The trajectory
publisher too: in real time the controller faults on a reference older than 100 ms
(``reference_timeout``), and at normal scheduling beside two CPU hogs it was starved that
long in 2 of 4 runs of 30 s (``bench/bench_recipe.py --via runner --hogs 2``); in lock-step
its setpoints must stay ahead of the ticks, and a period is a chain of wake-ups (command ->
simulator -> joint_states -> controller -> command), each of which would otherwise wait its
turn behind the recorder. The recorder runs RECORDER_RT_BELOW under them, and in lock-step
the simulator paces itself by the recorder's progress (RECORDER_LEAD), so the loop cannot
starve it.
"""

RECORDER_RT_BELOW = 10
"""
The recorder's SCHED_FIFO priority is this much below ``--rt-priority`` (40 by default).

Above every process at normal scheduling, so other work on the machine cannot starve it
of the CPU while the loop's writers keep only 100 samples (0.1 s), and below the loop, so
its batches (every 10 ms) never delay a tick. At normal scheduling, beside two CPU hogs,
it left joint_states gaps of up to a second in a 30 s real-time run (doc/realtime.md).
"""

REALTIME_TICKS: dict[str, dict[str, float]] = {
    'sim': {'tick_offset': 0.0, 'tick_spin': 0.0},
    'controller': {'tick_offset': 6e-4, 'tick_spin': 2e-4},
}
"""
Real time: where the simulator's and the controller's 1 kHz ticks fall (ros.ticker).

The simulator ticks on whole milliseconds of the wall clock and the controller 0.6 ms
later, when the state of the same millisecond has arrived in nearly every period. Both
ticks are driven by the nodes' spin loops (ros.ticker.TickDriver). The controller wakes
0.2 ms early, takes the joint state and sleeps again until its tick, so the tick's time
and its command do not wait on the state's handling: measured beside a bare loop in the
same runs, period error p99 210 against 292 us and latency p99 0.94 against 1.11 ms
without, for about the same CPU (doc/realtime.md). The simulator does not wake early.
"""

RT_NODES = ('sim', 'controller', 'trajectory')
"""The nodes that get ``--rt-priority`` (in both modes)."""


def parse_param(text: str) -> tuple[str, str, str]:
    """
    Parse ``[node.]name:=value`` into (node key, name, value).

    The node defaults to the controller; it may be a key (sim, controller, trajectory,
    recorder) or a node name. A name with dots of its own (ROS's
    ``qos_overrides./joint_states.subscription.reliability``) is split at the first dot,
    and only when that names a node.
    """
    name, found, value = text.partition(':=')
    if not found:
        name, found, value = text.partition('=')
    if not found or not name:
        raise argparse.ArgumentTypeError(f'expected [node.]name:=value, got {text!r}')
    if name.startswith(QOS_OVERRIDES):
        return 'controller', name, value
    node, dot, bare = (name.partition('.') if QOS_OVERRIDES in name
                       else name.rpartition('.'))
    if not dot:
        return 'controller', name, value
    return node_key(node, text), bare, value


def parse_affinity(text: str) -> tuple[str, str]:
    """Parse ``node:cpus`` (``controller:1``, ``sim:2-3``) into (node key, CPU list)."""
    node, found, cpus = text.partition(':')
    if not found or not node or not cpus:
        raise argparse.ArgumentTypeError(f'expected node:cpus, got {text!r}')
    try:
        parse_cpu_list(cpus)
    except OrthosisError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return node_key(node, text), cpus


def node_key(node: str, text: str) -> str:
    """Return the key of ``node`` (a key or a node name) named in ``text``."""
    for key, (exe, _module) in NODE_KEYS.items():
        if node in (key, exe):
            return key
    raise argparse.ArgumentTypeError(
        f'unknown node {node!r} in {text!r}; use one of {", ".join(NODE_KEYS)}')


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line naming the fault, exit code 2."""

    def error(self, message: str):
        """Print ``PROG: error: MESSAGE`` on stderr and exit 2 (no usage block)."""
        self.exit(2, f'{self.prog}: error: {message}\n')


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of ``orthosis_experiment``."""
    parser = OneLineParser(
        prog='orthosis_experiment',
        description='Run the simulator, controller, trajectory and recorder nodes on a '
                    'scenario and leave DIR/bag and DIR/manifest.json.')
    parser.add_argument('--scenario',
                        help='scenario name (config/scenarios/) or path to a scenario file '
                             '(required unless --compare, which defaults to comparison)')
    parser.add_argument('--mode', choices=SIM_MODES, default=SIM_MODES[0],
                        help='lockstep: sim time, deterministic; realtime: wall clock')
    parser.add_argument('--duration', type=float, default=None,
                        help='run length [s] (default: the scenario duration)')
    parser.add_argument('--out', required=True, type=Path, help='output folder DIR')
    parser.add_argument('--rt-priority', type=int, default=DEFAULT_RT_PRIORITY,
                        choices=range(0, 100), metavar='{0..99}',
                        help='SCHED_FIFO priority of the simulator, controller and '
                             f'trajectory publisher (the recorder runs {RECORDER_RT_BELOW} '
                             'below) '
                             f'(default {DEFAULT_RT_PRIORITY}, as ros2_control; 0 = normal '
                             'scheduling; without the permission the nodes say so and run on)')
    parser.add_argument('--cpu-affinity', action='append', default=[], type=parse_affinity,
                        metavar='NODE:CPUS',
                        help='CPUs a node runs on (repeatable; e.g. controller:1 or sim:2-3), '
                             "as ros2_control's cpu_affinity: for cores kept free of other "
                             'work (isolcpus)')
    parser.add_argument('--controller', choices=LAWS, default='ntsm', help='control law')
    parser.add_argument('--ideal-sensing', action='store_true',
                        help="give the controller the plant's exact angle and velocity "
                             "instead of the scenario's encoder (the reference case)")
    parser.add_argument('--param', action='append', default=[], type=parse_param,
                        metavar='[NODE.]NAME:=VALUE',
                        help='set a node parameter (repeatable); NODE is sim, controller '
                             '(default), trajectory or recorder')
    parser.add_argument('--command-message', choices=COMMAND_MESSAGES, default=None,
                        help='message on current_command, for the controller and the '
                             'simulator alike (default float64; float64_multi_array as a '
                             'forward_command_controller takes)')
    parser.add_argument('--command-interface', choices=COMMAND_INTERFACES, default=None,
                        help='unit of the command on both ends (default current [A]; effort '
                             '[N m] needs --torque-per-current)')
    parser.add_argument('--torque-per-current', type=float, default=None, metavar='K',
                        help='effort: joint torque per ampere [N m/A], gear included, '
                             'on both ends')
    parser.add_argument('--namespace', default='', help='namespace of all four nodes')
    parser.add_argument('--legs', nargs='+', default=None, metavar='LEG',
                        help='run one simulator, controller and trajectory per leg under '
                             f'/NAMESPACE/LEG (NAMESPACE defaults to {LEGS_NAMESPACE}) and '
                             'one recorder for all in /NAMESPACE; in lock-step the first '
                             "leg's simulator owns /clock for all legs")
    parser.add_argument('--domain-id', type=int, default=None,
                        help="ROS_DOMAIN_ID of the run (default: the environment's "
                             'ROS_DOMAIN_ID, else a fresh random one, 1..100)')
    parser.add_argument('--compare', action='store_true',
                        help='run the scenario (default: comparison) for P, PI, PD, PID and '
                             'NTSM in lock-step, one run each in DIR/<law>, and write the '
                             'Fig. 15 table (DIR/comparison.md) and figures (DIR/report)')
    return parser


def fresh_domain_id() -> int:
    """Return a random domain id in 1..100 other than the caller's own."""
    own = os.environ.get('ROS_DOMAIN_ID', '0')
    choices = [i for i in range(1, 101) if str(i) != own]
    return random.SystemRandom().choice(choices)


def ros_environment(environ: Mapping[str, str], domain_id: int | None,
                    ) -> tuple[dict[str, str], int, str]:
    """
    Return the run's environment, its ``ROS_DOMAIN_ID`` and a line saying where both came from.

    The domain is ``--domain-id``, else the user's ``ROS_DOMAIN_ID``, else a fresh random
    one; the discovery range is the user's ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (with their
    ``ROS_STATIC_PEERS``), else LOCALHOST with the package's DDS profile.
    """
    own = environ.get('ROS_DOMAIN_ID', '').strip()
    if domain_id is not None:
        where = f'ROS_DOMAIN_ID={domain_id} (--domain-id)'
    elif own:
        try:
            domain_id = int(own)
        except ValueError:
            raise OrthosisError(f'ROS_DOMAIN_ID={own!r} in the environment is not a '
                                'number') from None
        where = f'ROS_DOMAIN_ID={domain_id} (kept from the environment)'
    else:
        domain_id = fresh_domain_id()
        where = f'ROS_DOMAIN_ID={domain_id} (fresh)'
    if not 0 <= domain_id <= 232:
        raise OrthosisError(f'ROS_DOMAIN_ID must lie in [0, 232], got {domain_id}')
    env = localhost_env(environ, domain_id)
    user_range = environ.get(RANGE_VARIABLE, '').strip()
    if user_range:
        env[RANGE_VARIABLE] = user_range
        if environ.get('ROS_STATIC_PEERS'):
            env['ROS_STATIC_PEERS'] = environ['ROS_STATIC_PEERS']
        if user_range != 'LOCALHOST' and not environ.get(PROFILE_VARIABLE):
            env.pop(PROFILE_VARIABLE, None)   # its 127.0.0.1 locator would cut other hosts off
        where += f', {RANGE_VARIABLE}={user_range} (kept from the environment)'
    else:
        where += ', LOCALHOST discovery'
    env['PYTHONUNBUFFERED'] = '1'
    return env, domain_id, where


def node_params(args: argparse.Namespace, scenario, duration: float,
                ) -> dict[str, dict[str, str]]:
    """
    Return ``{node key: {name: -p value}}``: the runner's settings, the user's over them.

    The bag goes to ``args.out/bag``; with ``args.out`` None the recorder picks its folder.
    """
    sim_time = args.mode == 'lockstep'
    common = {'use_sim_time': 'true' if sim_time else 'false'}
    ref = scenario.reference
    ticks = {key: {name: repr(value) for name, value in timing.items()}
             for key, timing in REALTIME_TICKS.items()}
    params: dict[str, dict[str, str]] = {
        'recorder': {**common, **({RECORDER_OUTPUT: str(args.out / 'bag')}
                                  if args.out is not None else {})},
        'sim': {'mode': args.mode, 'scenario': str(scenario.source or args.scenario),
                'time_origin': repr(TIME_ORIGIN), 'duration': repr(duration),
                **({'recorder_lead': repr(RECORDER_LEAD)} if sim_time else ticks['sim']),
                **({'ideal_sensing': 'true'} if scenario.encoder.ideal else {})},
        'controller': {**common, 'law': args.controller,
                       **({'stall_timeout': repr(CONTROLLER_STALL_TIMEOUT),
                           'tick_source': 'joint_states'} if sim_time
                          else {'state_timeout': repr(CONTROLLER_STATE_TIMEOUT),
                                # The run is scored from t0: where the controller
                                # activates itself (the launch file), at once.
                                'autostart_settle': '0.0',
                                **ticks['controller']}),
                       'current_limit': repr(float(scenario.current_limit)),
                       'filter_cutoff_hz': repr(float(scenario.filter_cutoff_hz)),
                       **{name: value if isinstance(value, str) else repr(value)
                          for name, value in
                          scenario.encoder.controller_settings(
                              scenario.orthosis.gear_ratio).items()},
                       **({'estimate_velocity': 'false'} if scenario.encoder.ideal else {})},
        'trajectory': {**common,
                       'rate_hz': repr(REFERENCE_RATE_HZ),
                       **({'lead': repr(TRAJECTORY_LEAD)} if sim_time else {}),
                       'time_origin': repr(TIME_ORIGIN) if sim_time else '-1.0',
                       'profile': str(ref.get('profile', 'sinusoid')),
                       **{key: repr(float(ref[key])) for key in
                          ('mean', 'amplitude', 'frequency', 'smooth_start') if key in ref}},
    }
    for name in COMMAND_PARAMETERS:
        value = getattr(args, name, None)
        if value is not None:
            params['controller'][name] = params['sim'][name] = (
                repr(float(value)) if isinstance(value, float) else str(value))
    for key, name, value in args.param:
        params[key][name] = value
    same_command(params['controller'], params['sim'])
    return params


def node_specs(args: argparse.Namespace, scenario, duration: float,
               params: dict[str, dict[str, str]] | None = None) -> list[NodeSpec]:
    """Return the four nodes' specs: recorder first, so it hears the run from its start."""
    if params is None:
        params = node_params(args, scenario, duration)
    affinity = dict(args.cpu_affinity)
    specs = []
    for key in ('recorder', 'sim', 'controller', 'trajectory'):
        exe, module = NODE_KEYS[key]
        ros_args = []
        if args.namespace:
            ros_args += ['-r', f'__ns:=/{args.namespace.strip("/")}']
        for name, value in params[key].items():
            ros_args += ['-p', f'{name}:={value}']
        priority = (args.rt_priority if key in RT_NODES
                    else args.rt_priority - RECORDER_RT_BELOW if key == 'recorder' else 0)
        env = {RT_PRIORITY_VARIABLE: str(priority)} if min(args.rt_priority, priority) > 0 else {}
        if key in affinity:
            env[CPU_AFFINITY_VARIABLE] = affinity[key]
        specs.append(NodeSpec(key, exe, module, ros_args, env))
    return specs


def same_command(controller: dict[str, str], sim: dict[str, str]) -> CommandForm:
    """
    Give the simulator the controller's command form (or the reverse); return it.

    ``command_message``, ``command_interface`` and ``torque_per_current`` set on one node
    are set on the other; set on both to different values, or an invalid form (effort
    without ``torque_per_current``), raise OrthosisError naming the fault before any
    node starts.
    """
    for name in COMMAND_PARAMETERS:
        ours, theirs = controller.get(name), sim.get(name)
        if ours is not None and theirs is not None and ours != theirs:
            raise OrthosisError(f'{name} differs between the controller ({ours}) and the '
                                f'simulator ({theirs}); the two ends need one command form')
        value = ours if ours is not None else theirs
        if value is not None:
            controller[name] = sim[name] = value
    values: dict[str, object] = dict(controller)
    try:
        values['torque_per_current'] = float(controller.get('torque_per_current', 0.0))
    except ValueError:
        raise OrthosisError('torque_per_current must be a number, got '
                            f"{controller.get('torque_per_current')!r}") from None
    return CommandForm.from_values(values)


def legs_namespace(args: argparse.Namespace) -> str:
    """Return the namespace above the legs of a ``--legs`` run (no slashes)."""
    return args.namespace.strip('/') or LEGS_NAMESPACE


def check_legs(legs: Sequence[str]) -> None:
    """Refuse ``--legs`` that are not distinct ROS name tokens (letters, digits, _)."""
    bad = [leg for leg in legs if not re.fullmatch(r'[A-Za-z_][A-Za-z0-9_]*', leg)]
    if bad or len(set(legs)) != len(legs):
        raise OrthosisError('--legs must be distinct names of letters, digits and _ (not '
                            f"starting with a digit), got {' '.join(legs)}")


def leg_specs(args: argparse.Namespace, params: dict[str, dict[str, str]]) -> list[NodeSpec]:
    """
    Return the specs of a run with ``args.legs``: one recorder, then each leg's three nodes.

    Every leg has the same parameters (``params``, from :func:`node_params`), its nodes
    under ``/NS/LEG``; the recorder in ``/NS`` records every leg's topics and the
    simulators pace on its ``recorder_progress``. In lock-step the first leg's simulator
    owns /clock (``clock_peers``: the other legs' joint_states) and the others publish
    none, so every leg steps exactly as in a single-leg run; with more than one leg the
    controllers tick on that /clock (``tick_source:=clock``), so no leg ticks ahead of the
    references, which follow it.
    """
    ns = legs_namespace(args)
    legs = list(args.legs)
    check_legs(legs)
    if args.mode == 'lockstep' and len(legs) > 1:
        params = {**params, 'controller': {**params['controller'], 'tick_source': 'clock'}}
    single = argparse.Namespace(**{**vars(args), 'namespace': ''})
    base = node_specs(single, None, 0.0, params)
    by_key = {spec.key: spec for spec in base}
    recorded = [f'{leg}/{topic}' for leg in legs for topic in CONTRACT if topic != CLOCK]
    recorder = by_key['recorder']
    specs = [NodeSpec('recorder', recorder.name, recorder.module,
                      ['-r', f'__ns:=/{ns}', *recorder.ros_args,
                       '-p', f"topics:=[{','.join(['/clock', *recorded])}]"], recorder.env)]
    lockstep = args.mode == 'lockstep'
    for i, leg in enumerate(legs):
        for key in ('sim', 'controller', 'trajectory'):
            spec = by_key[key]
            extra = ['-r', f'__ns:=/{ns}/{leg}']
            if key == 'sim':
                extra += ['-r', f'{RECORDER_PROGRESS}:=/{ns}/{RECORDER_PROGRESS}']
                if lockstep and i == 0 and len(legs) > 1:
                    peers = ','.join(f'/{ns}/{other}/{JOINT_STATES}' for other in legs[1:])
                    extra += ['-p', f'clock_peers:={peers}']
                elif lockstep and i > 0:
                    extra += ['-p', 'publish_clock:=false']
            specs.append(NodeSpec(f'{leg}/{key}', spec.name, spec.module,
                                  [*extra, *spec.ros_args], spec.env))
    return specs


def _log(text: str) -> None:
    print(f'[orthosis_experiment] {text}', flush=True)


def run(args: argparse.Namespace) -> int:
    """Run one experiment; return the exit code (0 ok, 1 failed)."""
    from orthosis_sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if getattr(args, 'ideal_sensing', False):
        scenario = scenario.with_ideal_sensing()
    duration = float(scenario.duration if args.duration is None else args.duration)
    if not duration > 0.0:
        raise OrthosisError(f'--duration must be > 0, got {duration!r}')
    params = node_params(args, scenario, duration)   # a bad parameter fails here, first
    check_run(params, args.mode, scenario.control_period)
    env, domain_id, where = ros_environment(os.environ, args.domain_id)
    check_out(args.out)
    log_dir = args.out / 'logs'
    log_dir.mkdir(parents=True, exist_ok=True)
    os.environ.update(env)   # the runner's participant too
    if 'ROS_STATIC_PEERS' not in env:
        os.environ.pop('ROS_STATIC_PEERS', None)
    from orthosis_ntsm.runner.session import Session

    specs = (leg_specs(args, params) if getattr(args, 'legs', None)
             else node_specs(args, scenario, duration, params))
    manifest = runner_manifest.start_manifest(args, scenario, duration, domain_id)
    _log(f'scenario {scenario.name!r} ({scenario.source}), {args.mode}, {duration:g} s, '
         f'law {args.controller}, {where}, out {args.out}')
    session = Session(args, specs, env, log_dir, duration, _log, scenario.control_period)
    code = session.run(manifest)
    legs = [f'/{legs_namespace(args)}/{leg}' for leg in args.legs] if getattr(
        args, 'legs', None) else ['']
    if code == 0 and not session.interrupted:
        code = max(check_bag(args.out / 'bag', args.mode, manifest, leg) for leg in legs)
    written = write_params_files(args.out / PARAMS_FOLDER,
                                 manifest.get(runner_manifest.PARAMETERS, {}))
    if written:
        _log(f'wrote {len(written)} params files to {args.out / PARAMS_FOLDER} (for '
             '--ros-args --params-file)')
    manifest['end_time'] = datetime.datetime.now(datetime.timezone.utc).isoformat()
    runner_manifest.write(args.out / runner_manifest.FILE_NAME, manifest)
    _log(f'wrote {args.out / runner_manifest.FILE_NAME}')
    if code == 0 and not session.interrupted:
        for leg in legs:
            print_summary(args.out, _log, leg)
    return code


PARAMS_FOLDER = 'params'
"""``DIR/params/<node>.yaml``: each node's parameters as the run had them."""

NOT_IN_PARAMS_FILES = ('qos_overrides.', 'start_type_description_service')
"""rclpy's own parameters, left out of the params files (they configure rclpy, not the node)."""


def _node_qos_override(name: str, node: str | None) -> bool:
    """Return True for a QoS override of one of ``node``'s own data topics (QOS_OVERRIDABLE)."""
    if node is None or not name.startswith(QOS_OVERRIDES):
        return False
    topic, _, rest = name[len(QOS_OVERRIDES):].rpartition('.')[0].rpartition('.')
    return (topic.rsplit('/', 1)[-1], rest) in QOS_OVERRIDABLE.get(node, ())


def params_file_text(values: Mapping[str, object], node: str | None = None) -> str:
    """
    Return a ROS 2 params file (``--params-file``) of one node's parameter values.

    The key is ``/**``: the file applies to the node it is given to, whatever its name and
    namespace (a played controller need not be named as in the run). rclpy's own parameters
    are left out, but not the QoS overrides of ``node``'s data topics (a best-effort
    ``joint_states`` reader, ...): the run needed them.
    """
    import yaml

    kept = {name: value for name, value in sorted(values.items())
            if not name.startswith(NOT_IN_PARAMS_FILES) or _node_qos_override(name, node)}
    return yaml.safe_dump({'/**': {'ros__parameters': kept}}, sort_keys=False)


def write_params_files(folder: Path, parameters: Mapping[str, Mapping[str, object]],
                       ) -> list[Path]:
    """Write ``folder/<node>.yaml`` for each ``{node fqn: {name: value}}``; return the paths."""
    paths = []
    names = [fqn.rsplit('/', 1)[-1] for fqn in parameters]
    for fqn, values in sorted(parameters.items()):
        if not values:
            continue
        folder.mkdir(parents=True, exist_ok=True)
        name = fqn.rsplit('/', 1)[-1]
        if names.count(name) > 1:   # several legs: left_orthosis_sim.yaml, ...
            name = '_'.join(fqn.strip('/').split('/')[1:])
        path = folder / f'{name}.yaml'
        path.write_text(params_file_text(values, fqn.rsplit('/', 1)[-1]), encoding='utf-8')
        paths.append(path)
    return paths


def print_summary(out: Path, log: Callable[[str], None], namespace: str = '') -> dict | None:
    """Print the run's (``namespace``: one leg's) errors and currents as orthosis_score does."""
    from orthosis_ntsm.analysis.score import score_bag

    try:
        _, metrics = score_bag(out, namespace=namespace)
    except Exception as exc:  # noqa: B902 - a courtesy: never fail a finished run on it
        log(f'no metrics summary: {type(exc).__name__}: {exc}')
        return None
    log(f'metrics: max |e| = {metrics["max_error"]:.4f} rad, RMS e = '
        f'{metrics["rms_error"]:.4f} rad, RMS current = {metrics["rms_current"]:.3f} A, '
        f'peak current = {metrics["peak_current"]:.3f} A (orthosis_score {out}'
        + (f' --namespace {namespace})' if namespace else ')'))
    return metrics


def check_bag(bag: Path, mode: str, manifest: dict, namespace: str = '') -> int:
    """Check the bag the run left (``namespace``: one leg's topics); 0, or 1 naming the gaps."""
    from orthosis_ntsm.bag.check import check_lockstep
    from orthosis_ntsm.bag.check import check_realtime

    try:
        if mode == 'lockstep':
            steps = int(manifest.get('simulator_status', {}).get('steps', -1))
            if steps < 0:
                raise OrthosisError('no simulator status: the steps to check against are '
                                    'unknown')
            problems = check_lockstep(bag, steps, namespace)
        else:
            problems = check_realtime(bag, namespace=namespace)
    except OrthosisError as exc:
        problems = [f'bag unreadable: {exc}']
    if namespace:
        problems = [f'{namespace}: {problem}' for problem in problems]
        previous = manifest.get('bag_check', 'complete')
        problems = (previous if isinstance(previous, list) else []) + problems
    manifest['bag_check'] = problems or 'complete'
    if not problems:
        _log(f'bag complete{f" for {namespace}" if namespace else ""}')
        return 0
    for problem in problems:
        _log(f'bag incomplete: {problem}')
    manifest['failure'] = 'bag incomplete: ' + '; '.join(problems)
    manifest['status'] = 'incomplete'
    return 1


def check_out(out: Path) -> None:
    """Refuse an ``--out`` that holds an earlier run or cannot be written, before starting."""
    for name in ('bag', 'manifest.json', 'logs', PARAMS_FOLDER):
        if (out / name).exists():
            raise OrthosisError(f'{out / name} exists already (an earlier run); '
                                'choose a new --out')
    out.mkdir(parents=True, exist_ok=True)
    probe = out / '.orthosis_write_probe'
    probe.write_text('')
    probe.unlink()


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.scenario is None and not args.compare:
        parser.error('--scenario is required (or give --compare)')
    if args.legs:
        check_legs(args.legs)
    if args.compare and args.legs:
        raise OrthosisError('--legs runs one experiment; it cannot be given with --compare')
    if args.compare:
        from orthosis_ntsm.cli.compare import run_comparison
        run_comparison(args.out, args.duration, scenario=args.scenario or 'comparison',
                       log=_log)
        print((args.out / 'comparison.md').read_text(), end='')
        return 0
    from orthosis_ntsm.cli.param_check import check_params
    check_params(args.param)
    return run(args)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``orthosis_experiment`` (2: bad input, one line, nothing started)."""
    return run_tool(_main, argv, 'orthosis_experiment')


if __name__ == '__main__':
    sys.exit(main())
