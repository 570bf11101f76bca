# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The experiment runner.

Node processes, the runner's own graph node, one run from start to stop.
"""
