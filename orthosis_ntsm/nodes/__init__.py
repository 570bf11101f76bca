# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The executables' ROS node shells.

Controller, trajectory publisher, simulator, recorder, player.
"""
