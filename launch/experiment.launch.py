# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Launch the simulator, controller, trajectory and recorder nodes (for ros2 launch).

``ros2 launch orthosis_ntsm experiment.launch.py scenario:=dummy mode:=lockstep``.
The nodes get the settings ``orthosis_experiment`` gives them (the 100 Hz reference, the
controller's watchdog timeouts, recorder pacing and SCHED_FIFO for the loop), taken from
:mod:`orthosis_ntsm.experiment`. Unlike the runner this does not wait for the graph before
starting: the simulator is given ``autostart:=true`` and, in lock-step, republishes its
state after ``stall_timeout`` until the controller answers. Stop it with Ctrl-C; the
recorder closes its bag on SIGINT.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.actions import OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from orthosis_ntsm.experiment import CONTROLLER_STALL_TIMEOUT
from orthosis_ntsm.experiment import CONTROLLER_STATE_TIMEOUT
from orthosis_ntsm.experiment import DEFAULT_RT_PRIORITY
from orthosis_ntsm.experiment import RECORDER_LEAD
from orthosis_ntsm.experiment import REALTIME_TICKS
from orthosis_ntsm.experiment import REFERENCE_RATE_HZ
from orthosis_ntsm.experiment import RT_NODES
from orthosis_ntsm.experiment import TIME_ORIGIN
from orthosis_ntsm.ros_env import RT_PRIORITY_VARIABLE

PACKAGE = 'orthosis_ntsm'


def _nodes(context, *args, **kwargs):
    """Return the four nodes for the launch arguments in ``context``."""
    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context)

    mode = arg('mode')
    lockstep = mode == 'lockstep'
    namespace = arg('namespace')
    common = {'use_sim_time': lockstep}
    sim = {'mode': mode, 'scenario': arg('scenario'), 'autostart': True,
           'time_origin': TIME_ORIGIN, 'duration': float(arg('duration')),
           **({'recorder_lead': RECORDER_LEAD} if lockstep else REALTIME_TICKS['sim'])}
    controller = {**common, 'autostart': True, 'law': arg('law'),
                  **({'stall_timeout': CONTROLLER_STALL_TIMEOUT} if lockstep
                     else {'state_timeout': CONTROLLER_STATE_TIMEOUT,
                           **REALTIME_TICKS['controller']})}
    trajectory = {**common, 'rate_hz': REFERENCE_RATE_HZ,
                  'time_origin': TIME_ORIGIN if lockstep else -1.0}
    recorder = {**common, 'output': arg('bag')}
    nodes = (('recorder', 'bag_recorder', recorder), ('sim', 'orthosis_sim', sim),
             ('controller', 'ntsm_controller', controller),
             ('trajectory', 'trajectory_publisher', trajectory))
    return [
        Node(package=PACKAGE, executable=executable, namespace=namespace,
             parameters=[parameters], output='screen',
             additional_env=({RT_PRIORITY_VARIABLE: str(DEFAULT_RT_PRIORITY)}
                             if key in RT_NODES.get(mode, ()) else {}))
        for key, executable, parameters in nodes]


def generate_launch_description() -> LaunchDescription:
    """Return the launch description: arguments, then the nodes."""
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='dummy',
                              description='scenario name or path'),
        DeclareLaunchArgument('mode', default_value='lockstep',
                              description='lockstep or realtime'),
        DeclareLaunchArgument('law', default_value='ntsm',
                              description='ntsm, pid, pi, pd or p'),
        DeclareLaunchArgument('duration', default_value='0.0',
                              description='simulated seconds; 0 = until Ctrl-C'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the four nodes'),
        DeclareLaunchArgument('bag', default_value='',
                              description="bag folder; '' = the recorder's default"),
        OpaqueFunction(function=_nodes),
    ])
