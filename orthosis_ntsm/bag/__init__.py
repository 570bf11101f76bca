# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Run storage without ROS.

Rosbag2 bags (sqlite3 and MCAP) through rosbags, and the run manifest.
"""
