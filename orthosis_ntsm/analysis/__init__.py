# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""Offline analysis of runs: scoring, reports and figures."""
