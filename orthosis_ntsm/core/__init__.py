# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The pure control core.

Laws, bounds, filters, reference, metrics, safety and the parameter tables. Never imports
rclpy.
"""
