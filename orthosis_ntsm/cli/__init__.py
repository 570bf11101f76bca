# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""Command-line tools: experiment, simulate, score, replay, bounds, bag recovery, demo."""
