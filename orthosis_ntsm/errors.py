# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""Exceptions raised by orthosis_ntsm; each message names the fault."""


class OrthosisError(Exception):
    """Base class of every error this package raises on purpose."""


class ParameterError(OrthosisError, ValueError):
    """A parameter is unknown or outside its allowed range."""


class RangeOfMotionError(OrthosisError, ValueError):
    """A reference or a state lies outside the knee's range of motion."""


class ScenarioError(OrthosisError, ValueError):
    """A scenario is unknown or its file is invalid."""


class BagError(OrthosisError):
    """A bag is unreadable, corrupt, truncated or lacks what is asked of it."""


class SpecError(OrthosisError, ValueError):
    """A sweep or tuning spec is unreadable, or names something that does not exist."""
