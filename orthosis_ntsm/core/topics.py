# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""The graph's names, once: topics with their ROS 2 types, nodes, the joint."""

JOINT_STATES = 'joint_states'
REFERENCE = 'reference'
CURRENT_COMMAND = 'current_command'
CONTROLLER_STATE = 'controller_state'
HUMAN_TORQUE = 'human_torque'
CLOCK = '/clock'
RECORDER_PROGRESS = 'recorder_progress'
"""rosgraph_msgs/msg/Clock: how far the recorder's slowest per-step topic is recorded."""
ESTOP = 'estop'
"""std_msgs/msg/Bool: true latches the controller's e-stop."""

CONTRACT: dict[str, str] = {
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    REFERENCE: 'trajectory_msgs/msg/JointTrajectory',
    CURRENT_COMMAND: 'std_msgs/msg/Float64',
    CONTROLLER_STATE: 'std_msgs/msg/Float64MultiArray',
    HUMAN_TORQUE: 'std_msgs/msg/Float64',
    CLOCK: 'rosgraph_msgs/msg/Clock',
}
"""Topic name -> message type, for every topic the package publishes or records."""

CONTROLLER_NODE = 'ntsm_controller'
TRAJECTORY_NODE = 'trajectory_publisher'
SIM_NODE = 'orthosis_sim'
RECORDER_NODE = 'bag_recorder'
PLAYER_NODE = 'orthosis_play'
"""Node names; each is also the node's executable (setup.py console scripts)."""

GRAPH_NODES = (SIM_NODE, CONTROLLER_NODE, TRAJECTORY_NODE, RECORDER_NODE)
"""The nodes of an experiment, in start order."""

DEFAULT_JOINT = 'knee'
"""The joint's name in joint_states and reference."""
