# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""The environment of every ROS process the package starts: loopback discovery, own domain."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

FASTDDS_PROFILE = Path(__file__).with_name('fastdds_profile.xml')
"""Fast DDS participant defaults: faster discovery of nodes that start together."""

PROFILE_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'


def localhost_env(base: Mapping[str, str], domain_id: int | None = None) -> dict[str, str]:
    """
    Return ``base`` with LOCALHOST discovery, ``domain_id`` if given, and our DDS profile.

    A profile file the user chose (``FASTRTPS_DEFAULT_PROFILES_FILE``) is kept;
    ``ROS_STATIC_PEERS`` is dropped, so no discovery traffic leaves the loopback.
    """
    env = dict(base)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_STATIC_PEERS', None)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    if not env.get(PROFILE_VARIABLE):
        env[PROFILE_VARIABLE] = str(FASTDDS_PROFILE)
    return env
