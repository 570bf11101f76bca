# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""The topic contract (msg_docs/): relative names and ROS 2 types."""

JOINT_STATES = 'joint_states'
REFERENCE = 'reference'
CURRENT_COMMAND = 'current_command'
CONTROLLER_STATE = 'controller_state'
HUMAN_TORQUE = 'human_torque'
CLOCK = '/clock'
RECORDER_PROGRESS = 'recorder_progress'
"""rosgraph_msgs/msg/Clock: the recorder's newest log time written (lock-step pacing)."""

CONTRACT: dict[str, str] = {
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    REFERENCE: 'trajectory_msgs/msg/JointTrajectory',
    CURRENT_COMMAND: 'std_msgs/msg/Float64',
    CONTROLLER_STATE: 'std_msgs/msg/Float64MultiArray',
    HUMAN_TORQUE: 'std_msgs/msg/Float64',
    CLOCK: 'rosgraph_msgs/msg/Clock',
}
"""Topic name -> message type, for every topic the package publishes or records."""

DEFAULT_JOINT = 'knee'
