# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
rclpy plumbing shared by the nodes.

Node entry point, parameters, QoS, ticker, draining, diagnostics, environment.
"""
