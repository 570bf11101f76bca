# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""Output current limit, applied after every law."""

from __future__ import annotations

import math

from orthosis_ntsm.errors import ParameterError


class CurrentLimit:
    """Clip a current command to ``[-max_current, max_current]`` and report saturation."""

    def __init__(self, max_current: float) -> None:
        if not (isinstance(max_current, (int, float)) and math.isfinite(max_current)
                and max_current > 0.0):
            raise ParameterError(
                f'parameter {"current_limit"!r} [A] = {max_current!r} must lie in (0, 100]')
        self.max_current = float(max_current)

    def apply(self, u: float) -> tuple[float, bool]:
        """Return ``(clipped u, saturated)``; a non-finite ``u`` gives ``(0.0, True)``."""
        if not math.isfinite(u):
            return 0.0, True
        if u > self.max_current:
            return self.max_current, True
        if u < -self.max_current:
            return -self.max_current, True
        return u, False
