# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Every parameter of every node, once: one table per node, in declaration order.

A table is a tuple of :class:`~orthosis_ntsm.core.paramspec.ParamSpec` (name, default, unit,
range, meaning, ``read_only`` for what a node reads once at start); adding a parameter is one
line in its table. :mod:`orthosis_ntsm.core.param_sets` makes each node's table a frozen,
typed parameter object that nodes and the core read by attribute.
The nodes declare from the tables (:mod:`orthosis_ntsm.ros.param_gate`), and
``python -m orthosis_ntsm.cli.param_files`` writes ``config/<node>.yaml`` and
``msg_docs/parameters.md`` from them. Adding a parameter is one line in its table.
"""

from __future__ import annotations

from dataclasses import replace
import math
from typing import Mapping

from orthosis_ntsm.core.command import COMMAND_INTERFACES
from orthosis_ntsm.core.command import COMMAND_MESSAGES
from orthosis_ntsm.core.pacing import PACES
from orthosis_ntsm.core.paramspec import defaults
from orthosis_ntsm.core.paramspec import lookup
from orthosis_ntsm.core.paramspec import nearest_hint
from orthosis_ntsm.core.paramspec import param_set
from orthosis_ntsm.core.paramspec import ParamSet
from orthosis_ntsm.core.paramspec import ParamSpec
from orthosis_ntsm.core.paramspec import validated
from orthosis_ntsm.core.paramspec import Value
from orthosis_ntsm.core.topics import CONTRACT
from orthosis_ntsm.core.topics import CONTROLLER_NODE
from orthosis_ntsm.core.topics import DEFAULT_JOINT
from orthosis_ntsm.core.topics import PLAYER_NODE
from orthosis_ntsm.core.topics import RECORDER_NODE
from orthosis_ntsm.core.topics import SIM_NODE
from orthosis_ntsm.core.topics import TRAJECTORY_NODE
from orthosis_ntsm.core.velocity import ESTIMATORS
from orthosis_ntsm.core.velocity import SENSOR_PLACEMENTS
from orthosis_ntsm.errors import ParameterError

__all__ = ['defaults', 'lookup', 'nearest_hint', 'ParamSet', 'ParamSpec', 'validated', 'Value']

RANGE_OF_MOTION = (0.0, 2.0 * math.pi / 3.0)
"""Knee range of motion [rad]: 0 is full extension, 2*pi/3 full flexion (paper section 2)."""


def _pos(name: str, default: float, unit: str, description: str,
         high: float = 1e3) -> ParamSpec:
    return ParamSpec(name, default, unit, description, low=0.0, high=high, low_open=True)


NTSM_PARAMS: tuple[ParamSpec, ...] = (
    _pos('alpha_s', 3.0, 's^gamma_s rad^(1-gamma_s)', 'surface gain alpha_s > 0, eq. (15)'),
    ParamSpec('gamma_s', 1.5, '', 'surface exponent, 1 < gamma_s < 2, eq. (15)',
              low=1.0, high=2.0, low_open=True, high_open=True),
    _pos('alpha_r', 5.0, '1/s^2', 'reaching gain on s, alpha_r > 0, eq. (25)'),
    _pos('beta_r', 1.0, 'rad^(1-gamma_r)/s^2', 'gain on |s|^gamma_r, beta_r > 0, eq. (25)'),
    ParamSpec('gamma_r', 0.5, '', 'reaching exponent, 0 < gamma_r < 1, eq. (25)',
              low=0.0, high=1.0, low_open=True, high_open=True),
    _pos('a0', 2.0, 'rad/s^2', 'constant term of the bound P on |f|, eq. (6)'),
    _pos('a1', 1.5, 'rad/s^2', '|cos(theta)| term of the bound P on |f|, eq. (6)'),
    _pos('a2', 0.5, '1/s', '|theta_dot| term of the bound P on |f|, eq. (6)'),
    _pos('kappa', 0.1, 'rad/s^2', 'reaching margin kappa > 0, eqs. (25), (35)'),
    _pos('lambda', 2.0, 'A s^2/rad', 'input gain, 1/lambda <= phi = cm/J, eq. (6)'),
    _pos('delta', 0.05, 'rad', 'boundary-layer thickness of sat_delta(s), eq. (46)'),
)
"""The NTSM gains with the paper's names; defaults are the experiment's (section 4)."""

PID_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('kp', 10.0, 'A/rad', 'proportional gain Kp, eq. (50)', low=0.0, high=1e4),
    ParamSpec('ki', 5.0, 'A/(rad s)', 'integral gain Ki, eq. (50)', low=0.0, high=1e4),
    ParamSpec('kd', 30.0, 'A s/rad', 'derivative gain Kd, eq. (50)', low=0.0, high=1e4),
)
"""The baseline gains; defaults are the paper's tuned PID (section 4)."""

PID_MODES: tuple[str, ...] = ('pid', 'pi', 'pd', 'p')
"""The baselines of eq. (50), each a PID with terms dropped."""

LAWS: tuple[str, ...] = ('ntsm',) + PID_MODES
"""Every control law, the paper's first."""

CONTROLLER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('law', 'ntsm', '', 'control law', choices=LAWS),
    ParamSpec('rate_hz', 1000.0, 'Hz', 'control rate (paper: 1 kHz sampling)',
              low=1.0, high=10000.0),
    ParamSpec('joint_name', DEFAULT_JOINT, '', 'joint selected by name from joint_states'),
    ParamSpec('current_limit', 8.0, 'A', 'output current limit applied after the law',
              low=0.0, high=100.0, low_open=True, read_only=True),
    ParamSpec('filter_cutoff_hz', 100.0, 'Hz',
              'first-order low-pass on the measured angle; 0 turns it off',
              low=0.0, high=5000.0),
    ParamSpec('estimate_velocity', True, '',
              'estimate velocity from the encoder angle (velocity_estimator); false: use '
              "joint_states' velocity (the drive's)"),
    ParamSpec('velocity_estimator', 'kalman', '',
              'kalman: model-based with the Kalman gain of the sensor_* encoder, and the law '
              'reads its angle estimate; observer: the same model, poles at '
              'observer_bandwidth_hz; levant: robust exact differentiator; difference: '
              'backward difference + low-pass (paper)', choices=ESTIMATORS),
    ParamSpec('velocity_cutoff_hz', 20.0, 'Hz',
              'difference: low-pass on the differenced angle', low=0.0, high=5000.0,
              low_open=True),
    ParamSpec('levant_lipschitz', 5000.0, 'rad/s^3',
              'levant: bound L on the third derivative of theta', low=0.0, high=1e6,
              low_open=True),
    ParamSpec('observer_bandwidth_hz', 5.0, 'Hz',
              'observer: triple pole of the error dynamics', low=0.0, high=200.0,
              low_open=True),
    ParamSpec('observer_input_gain', 3.18, 'rad/(s^2 A)',
              "observer: input gain b = cm/J of its model theta'' = b i + d; default: the "
              'default orthosis alone (5.525 N m/A / 1.735 kg m^2), orthosis_identify '
              "writes a rig's; 0 drops the current from the model", low=0.0, high=1e3),
    ParamSpec('kalman_disturbance_psd', 0.003, 'rad^2/s^5',
              'kalman: intensity of the white jerk that drives the disturbance state; '
              'larger follows faster, smooths less', low=0.0, high=1e9, low_open=True),
    ParamSpec('sensor_counts', 32768, '',
              'the encoder the controller is told about: counts per encoder turn; 0 = not '
              "quantised (sets the kalman estimator's measurement noise)",
              low=0, high=1 << 30),
    ParamSpec('sensor_placement', 'joint', '',
              'joint: the encoder is on the knee axis; motor: on the motor, seen at the knee '
              'through sensor_gear', choices=SENSOR_PLACEMENTS),
    ParamSpec('sensor_gear', 130.0, '',
              'gear ratio between motor and knee, for a motor-side encoder', low=0.0,
              high=1e4, low_open=True),
    ParamSpec('sensor_noise', 1e-4, 'rad',
              'standard deviation of the angle noise of the encoder the controller is told '
              'about', low=0.0, high=1.0),
    ParamSpec('sensor_boundary_layer', 437.0, '',
              "ntsm: the boundary layer is at least this times the stated sensor's angle "
              'error (sqrt(sensor_noise^2 + count^2/12)), whatever delta; 0 turns it off',
              low=0.0, high=1e5),
)
"""Controller settings other than gains and safety."""

PROFILES: tuple[str, ...] = ('sinusoid', 'multisine')
"""Reference profiles: the paper's sinusoid and an excitation for identification."""

TRAJECTORY_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('rate_hz', 1000.0, 'Hz', 'publishing rate', low=1.0, high=10000.0),
    ParamSpec('profile', 'sinusoid', '',
              'sinusoid (paper); multisine: harmonics 1, 2, 3, 5, 8 of frequency with '
              'amplitudes ~1/k, peak = amplitude (identification)', choices=PROFILES),
    ParamSpec('mean', math.pi / 4.0, 'rad', 'mean knee angle (paper: pi/4)',
              low=RANGE_OF_MOTION[0], high=RANGE_OF_MOTION[1]),
    ParamSpec('amplitude', math.pi / 6.0, 'rad', 'sinusoid amplitude (paper: pi/6)',
              low=0.0, high=RANGE_OF_MOTION[1]),
    ParamSpec('frequency', 1.0, 'rad/s', 'angular frequency (paper: 1 rad/s)',
              low=0.0, high=20.0),
    ParamSpec('smooth_start', 0.0, 's', 'duration of a smooth fade-in of the sinusoid; 0 = off',
              low=0.0, high=60.0),
    ParamSpec('margin', 0.05, 'rad', 'distance the reference keeps from the range of motion',
              low=0.0, high=0.5),
)
"""Reference trajectory settings (paper section 4)."""


SAFETY_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('state_timeout', 0.01, 's',
              'FAULT when no valid joint state arrived for this long (10 periods at 1 kHz)',
              low=0.0, high=1.0, low_open=True, read_only=True),
    ParamSpec('position_margin', 0.05, 'rad',
              'excursion beyond the range of motion after which a joint state is rejected',
              low=0.0, high=0.5, read_only=True),
    ParamSpec('max_position_step', 0.05, 'rad',
              'a joint state further than this plus max_velocity x (stamp step) from the '
              'last accepted one is rejected as a position jump', low=0.0, high=1.0,
              low_open=True, read_only=True),
    ParamSpec('soft_limit_margin', 0.1, 'rad',
              'distance from 0 and 2pi/3 at which the soft-limit guard stops outward current',
              low=0.0, high=math.pi / 3.0, high_open=True, read_only=True),
    ParamSpec('k_position', 10.0, '1/s',
              'soft limits: allowed outward velocity per rad of distance to the soft limit',
              low=0.0, high=1e4, low_open=True, read_only=True),
    ParamSpec('k_velocity', 5.0, 'A s/rad',
              'soft limits: current per rad/s of velocity beyond the allowed band',
              low=0.0, high=1e4, low_open=True, read_only=True),
    ParamSpec('max_velocity', 4.0, 'rad/s',
              'joint velocity limit; faster outward motion is braked', low=0.0, high=50.0,
              low_open=True, read_only=True),
    ParamSpec('max_reference_velocity', 2.0, 'rad/s',
              'a faster reference (declared or by finite difference) is refused',
              low=0.0, high=50.0, low_open=True, read_only=True),
    ParamSpec('reference_margin', 0.0, 'rad',
              'a reference closer than this to 0 or 2pi/3 is refused', low=0.0, high=0.5,
              read_only=True),
    ParamSpec('reference_stamp_window', 5.0, 's',
              "a reference stamped further than this from the node's clock is refused "
              "(keep it above the trajectory's lead)", low=0.0, high=60.0, low_open=True,
              read_only=True),
    ParamSpec('reference_timeout', 0.1, 's',
              'enabling needs a valid reference younger than this; while enabled, older '
              'latches FAULT (stale_reference); a step is judged over at most this long',
              low=0.0, high=60.0, low_open=True, read_only=True),
    ParamSpec('autostart', False, '',
              'enable once, when a valid joint state and reference are in', read_only=True),
    ParamSpec('autostart_settle', 1.0, 's',
              'real time: autostart waits until joint states have come this long with no '
              'gap over state_timeout (a new graph settles); lock-step: not used',
              low=0.0, high=60.0, read_only=True),
)
"""Safety parameters; the controller node declares them next to CONTROLLER_PARAMS."""


TICK_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('tick_offset', 0.0, 's',
              'wall clock only: the ticks fall at whole multiples of the period plus this '
              '(their phase against other nodes); < the period', low=0.0, high=1.0),
    ParamSpec('tick_spin', 0.0, 's',
              'wall clock only: the tick wakes this early, takes its inputs and waits for '
              'its time (a sleep; on an rclpy timer a sleep and a 50 us busy-wait), so its '
              'time does not move with the input it handled; < the period',
              low=0.0, high=0.01),
)
"""Where a node's wall-clock ticks fall (see :mod:`orthosis_ntsm.ros.ticker`); sim time
ignores them."""


def check_tick_timing(period: float, offset: float, spin: float) -> None:
    """Raise ParameterError unless ``offset`` and ``spin`` [s] lie in [0, ``period``)."""
    for name, value in (('tick_offset', offset), ('tick_spin', spin)):
        if not 0.0 <= value < period:
            raise ParameterError(
                f'parameter {name!r} = {value!r} s must lie in [0, {period:g}) s, '
                'the tick period')


COMMAND_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('command_message', COMMAND_MESSAGES[0], '',
              'message on current_command: float64 (std_msgs/Float64) or '
              'float64_multi_array (std_msgs/Float64MultiArray, one entry, for a '
              'ros2_control forward_command_controller)',
              choices=COMMAND_MESSAGES, read_only=True),
    ParamSpec('command_interface', COMMAND_INTERFACES[0], '',
              'unit of the command: current [A] or effort [N m at the joint] = '
              'torque_per_current x current', choices=COMMAND_INTERFACES, read_only=True),
    ParamSpec('torque_per_current', 0.0, 'N m/A',
              'command_interface effort: joint torque per ampere (motor torque constant x '
              'gear ratio x efficiency); 0 = unset, refused with effort',
              low=0.0, high=1e4, read_only=True),
)
"""
The command's form (:class:`orthosis_ntsm.core.command.CommandForm`), the same names on the
controller and the simulator; the runner passes one set to both.
"""

QOS_OVERRIDES = 'qos_overrides.'
"""The prefix of ROS's QoS override parameters (rclpy ``QoSOverridingOptions``)."""

QOS_POLICIES: dict[str, tuple[str, ...]] = {
    'history': ('keep_last', 'keep_all', 'system_default'),
    'depth': (),
    'reliability': ('reliable', 'best_effort', 'system_default'),
}
"""The policies a node's overridable topics take (``with_default_policies``), and values."""

QOS_OVERRIDABLE: dict[str, tuple[tuple[str, str], ...]] = {
    CONTROLLER_NODE: (('joint_states', 'subscription'), ('reference', 'subscription'),
                      ('current_command', 'publisher')),
    SIM_NODE: (('joint_states', 'publisher'), ('current_command', 'subscription')),
}
"""Node -> its (topic, publisher or subscription) that take QoS overrides."""


def qos_override_spec(node: str, name: str) -> ParamSpec:
    """
    Return the spec of ``qos_overrides./<topic>.<publisher|subscription>.<policy>`` on ``node``.

    ROS declares these parameters itself, read-only, for the entities created with
    overrides; the spec here checks a start-up value before a node starts. Raises
    ParameterError naming what the node takes.
    """
    topic, kind, policy = (name[len(QOS_OVERRIDES):].rsplit('.', 2) + ['', ''])[:3]
    entities = QOS_OVERRIDABLE.get(node, ())
    if (topic.rsplit('/', 1)[-1], kind) not in entities or policy not in QOS_POLICIES:
        takes = ', '.join(f'{QOS_OVERRIDES}/{t}.{k}.<{"|".join(QOS_POLICIES)}>'
                          for t, k in entities) or 'none'
        raise ParameterError(f'unknown QoS override {name!r} for {node}; it takes {takes}')
    if policy == 'depth':
        return ParamSpec(name, 100, '', 'history depth', low=1, high=100000, read_only=True)
    return ParamSpec(name, QOS_POLICIES[policy][0], '', f'{policy} policy',
                     choices=QOS_POLICIES[policy], read_only=True)


TICK_SOURCES = ('clock', 'joint_states')
"""The controller's sim-time ticks: from /clock, or from the joint_states stamps."""

CONTROLLER_NODE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('diagnostics_rate_hz', 5.0, 'Hz',
              'rate of /diagnostics (steady clock, so it keeps going when sim time stops)',
              low=0.1, high=100.0),
    ParamSpec('stall_timeout', 0.03, 's',
              'FAULT and 0 A on the steady clock when neither a valid joint state nor a tick '
              'came for this long (wall time; a dead simulator stops sim time)',
              low=0.0, high=10.0, low_open=True, read_only=True),
    ParamSpec('tick_source', TICK_SOURCES[0], '',
              'sim time (use_sim_time) only: clock ticks on /clock; joint_states takes '
              'no /clock: the joint_states stamps are the sim time, a tick runs as a '
              'state stamped on the next period arrives (lock-step, doc/lockstep.md)',
              choices=TICK_SOURCES, read_only=True),
) + TICK_PARAMS
"""
Settings of the controller node itself, beside the core's tables.

``stall_timeout`` defaults to 30 ms: in lock-step the simulator answers each command
within about 1 ms, so 30 ms is 30 round trips of slack for a loaded machine, and with the
5 ms check period the output is at 0 A within about 35 ms of the last message, inside
50 ms. A tick pending for its reference is not a stall (the simulator answered), and a
pause of the controller process itself is not taken for one
(:class:`orthosis_ntsm.core.watchdog.StallWatchdog`)."""

CONTROLLER_SPECS: tuple[ParamSpec, ...] = (
    CONTROLLER_PARAMS + NTSM_PARAMS + PID_PARAMS + SAFETY_PARAMS + CONTROLLER_NODE_PARAMS
    + COMMAND_PARAMS)
"""Every parameter of ``ntsm_controller``."""

CONTROLLER_SETTINGS = tuple(spec.name for spec in CONTROLLER_PARAMS)
"""The controller's settings other than gains and safety (the core Controller's)."""

LOCKED_WHILE_ENABLED = ('law', 'joint_name')
"""
Controller parameters that change only while the output is not enabled.

A law change is refused while enabled rather than made bumpless: the laws keep different
states (the NTSM surface, the PID integrator), so there is no one rule that starts the new
law from the command in force, and one tick of a new law can jump by several amperes.
Disable, change the law, enable: the new law starts from its reset state with the output
at 0 A.
"""


def check_live_change(previous: ParamSet, proposed: ParamSet, enabled: bool) -> None:
    """Raise ParameterError when ``proposed`` changes a LOCKED_WHILE_ENABLED name while enabled."""
    if not enabled:
        return
    for name in LOCKED_WHILE_ENABLED:
        if proposed.value(name) != previous.value(name):
            raise ParameterError(f'parameter {name!r} can change only while the output is '
                                 'not enabled; call ~/enable with false first')


def safety_rules(params: ParamSet, rom: tuple[float, float] = RANGE_OF_MOTION) -> None:
    """
    Raise ParameterError unless the safety parameters of ``params`` are consistent.

    The soft-limit and reference margins are each less than half the range of motion, and
    ``max_reference_velocity <= max_velocity`` (a reference the guard would brake cannot be
    tracked).
    """
    half = 0.5 * (rom[1] - rom[0])
    for name in ('soft_limit_margin', 'reference_margin'):
        value = params.value(name)
        if value >= half:
            raise ParameterError(f'parameter {name!r} = {value!r} rad must be less '
                                 f'than half the range of motion ({half:.4f} rad)')
    if params.max_reference_velocity > params.max_velocity:
        raise ParameterError(
            f"parameter 'max_reference_velocity' = {params.max_reference_velocity!r} rad/s "
            f"must not exceed 'max_velocity' = {params.max_velocity!r} rad/s")


SafetyParams = param_set('SafetyParams', SAFETY_PARAMS,
                         "The controller's safety layer (the SafetySupervisor's settings).",
                         safety_rules, module=__name__)


def check_safety_params(values: Mapping[str, Value],
                        rom: tuple[float, float] = RANGE_OF_MOTION) -> None:
    """
    Raise ParameterError unless the safety parameters in ``values`` are consistent.

    Each known name is range-checked; missing names take their defaults; other names are
    ignored (``values`` may hold all the node's parameters); then :func:`safety_rules`
    for the range of motion ``rom``.
    """
    names = {spec.name for spec in SAFETY_PARAMS}
    safety_rules(SafetyParams.from_values(
        {k: v for k, v in values.items() if k in names}), rom)


TRAJECTORY_NODE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('time_origin', -1.0, 's',
              "ROS time at which scenario time is 0 (the simulator's time_origin); "
              'negative = the time of the first tick; real time: wall-clock seconds',
              low=-1.0, high=1e10),
    ParamSpec('joint_name', DEFAULT_JOINT, '', 'joint name written into the reference'),
    ParamSpec('lead', 0.0, 's',
              'publish the setpoints up to this far ahead of the clock (at least one '
              'period); sim time only, so the node can wake less often than it publishes',
              low=0.0, high=10.0),
)
"""Settings of the trajectory publisher that are not reference parameters."""

TRAJECTORY_SPECS: tuple[ParamSpec, ...] = TRAJECTORY_PARAMS + TRAJECTORY_NODE_PARAMS
"""Every parameter of ``trajectory_publisher``."""

SIM_MODES = ('lockstep', 'realtime')

SIM_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('mode', 'lockstep', '',
              'lockstep: one control period per command, publishes /clock; '
              'realtime: integrate on the wall clock, hold the last command',
              choices=SIM_MODES, read_only=True),
    ParamSpec('scenario', 'dummy', '',
              'scenario name in config/scenarios/ or a path to a scenario YAML file',
              read_only=True),
    ParamSpec('time_origin', 1.0, 's',
              'lockstep: sim time of the start (> 0: a sim-time timer waits for time to '
              'move); realtime: not used, the start is the wall time of ~/start',
              low=0.0, high=1e6, low_open=True, read_only=True),
    ParamSpec('duration', 0.0, 's', 'stop stepping after this much scenario time; 0 = unbounded',
              low=0.0, high=1e7),
    ParamSpec('autostart', False, '', 'start at once instead of waiting for ~/start'),
    ParamSpec('command_timeout', 0.05, 's',
              'realtime: apply zero current when no command arrived for this long (wall '
              'clock); lockstep: unused, each step applies the command that triggered it',
              low=0.0, high=10.0, low_open=True),
    ParamSpec('stall_timeout', 0.2, 's',
              'lockstep: republish the last joint_states and /clock after this long without '
              'a command (wall clock)', low=0.0, high=60.0, low_open=True),
    ParamSpec('recorder_lead', 0.0, 's',
              'lockstep: hold a command while the recorder (recorder_progress) is more than '
              'this much sim time behind, so a recorder short of CPU loses nothing; 0 = '
              'never wait', low=0.0, high=60.0),
    ParamSpec('ideal_sensing', False, '',
              "publish the plant's exact angle and velocity instead of the scenario's "
              'encoder and drive velocity (the reference case)', read_only=True),
    ParamSpec('publish_clock', True, '',
              'lockstep: publish /clock; false for the simulators of the other legs when '
              'one simulator owns /clock for several legs', read_only=True),
    ParamSpec('clock_peers', '', '',
              "lockstep: joint_states topics of the other legs' simulators, comma-separated; "
              '/clock then moves only once every leg has reached the same state time; '
              "'' = this leg alone", read_only=True),
    ParamSpec('joint_name', DEFAULT_JOINT, '', 'joint name written into joint_states',
              read_only=True),
    ParamSpec('diagnostics_rate_hz', 2.0, 'Hz',
              'rate of /diagnostics (steady clock); one also goes out at start and at the end',
              low=0.1, high=100.0),
) + tuple(replace(spec, read_only=True) for spec in TICK_PARAMS) + COMMAND_PARAMS
"""
Every parameter of ``orthosis_sim``.

In real time its ticks, and so its joint_states stamps, fall on the wall-clock grid of
``tick_offset``; a controller with a larger ``tick_offset`` then ticks at a fixed time
after each state.
"""

STORAGES = ('mcap', 'sqlite3')
"""rosbag2 storage plugins the recorder writes (the first is the default)."""

COMPRESSIONS = ('zstd', 'none')
"""MCAP chunk compressions the recorder writes (the first is the recorder's default; its
figures are in doc/recording.md)."""

RECORDER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('output', '', '', "bag folder; '' = rosbag2_<local time> here", read_only=True),
    ParamSpec('storage', STORAGES[0], '', 'rosbag2 storage plugin', choices=STORAGES,
              read_only=True),
    ParamSpec('topics', tuple(CONTRACT), '',
              "topics to record, resolved in the node's namespace", read_only=True),
    ParamSpec('poll_period', 0.1, 's', 'graph poll period for new publishers (steady clock)',
              low=0.0, high=60.0, low_open=True, read_only=True),
    ParamSpec('flush_period', 0.5, 's', 'flush to disk at least this often (steady clock)',
              low=0.0, high=60.0, low_open=True, read_only=True),
    ParamSpec('fsync', False, '', 'fsync after each flush', read_only=True),
    ParamSpec('compression', COMPRESSIONS[0], '',
              'MCAP chunk compression (zstd: smaller bags for a little more recorder CPU '
              'time); storage sqlite3 ignores it', choices=COMPRESSIONS, read_only=True),
)
"""Every parameter of ``bag_recorder``; its command-line options override them."""

PLAYER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('rate', 1.0, '', 'playback speed factor', low=0.0, high=1000.0, low_open=True,
              read_only=True),
    ParamSpec('clock', False, '',
              'publish /clock: header stamps of stamped messages, else log time',
              read_only=True),
    ParamSpec('topics', (), '', 'play only these topics; [] = all', read_only=True),
    ParamSpec('loop', False, '', 'start again at the end', read_only=True),
    ParamSpec('start', 0.0, 's', 'skip the first this many seconds of the bag',
              low=0.0, high=1e9, read_only=True),
    ParamSpec('wait_for', (), '',
              'wait until each of these played topics (or /clock with clock) has a subscriber',
              read_only=True),
    ParamSpec('pace', PACES[0], '',
              'with clock: play each joint state as a lock-step tick, the next once the '
              "controller's controller_state answered it (auto: when a controller is in the "
              'graph)', choices=PACES, read_only=True),
    ParamSpec('answer_timeout', 5.0, 's',
              'paced: exit 1 when the controller has not answered a tick for this long '
              '(wall time)', low=0.0, high=600.0, low_open=True, read_only=True),
)
"""Every parameter of ``orthosis_play``; its command-line options override them."""

NODE_TABLES: dict[str, tuple[ParamSpec, ...]] = {
    CONTROLLER_NODE: CONTROLLER_SPECS,
    TRAJECTORY_NODE: TRAJECTORY_SPECS,
    SIM_NODE: SIM_PARAMS,
    RECORDER_NODE: RECORDER_PARAMS,
    PLAYER_NODE: PLAYER_PARAMS,
}
"""Node name -> its parameter table."""
