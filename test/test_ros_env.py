# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""The environment of the package's ROS processes: loopback discovery, DDS profile, priority."""

import re

import pytest

from orthosis_ntsm.errors import OrthosisError
from orthosis_ntsm.ros_env import FASTDDS_PROFILE
from orthosis_ntsm.ros_env import localhost_env
from orthosis_ntsm.ros_env import request_rt_priority


def test_if_an_environment_is_prepared_then_expect_loopback_discovery_and_our_profile():
    env = localhost_env({'ROS_STATIC_PEERS': '10.0.0.9', 'PATH': '/bin'}, domain_id=42)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['ROS_DOMAIN_ID'] == '42' and 'ROS_STATIC_PEERS' not in env
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(FASTDDS_PROFILE)
    assert FASTDDS_PROFILE.is_file() and env['PATH'] == '/bin'


def test_if_the_user_chose_a_dds_profile_then_expect_it_kept():
    env = localhost_env({'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'})
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == '/etc/mine.xml'


def test_if_no_rt_priority_is_asked_then_expect_nothing_done():
    assert request_rt_priority({}) is None
    assert request_rt_priority({'ORTHOSIS_RT_PRIORITY': '0'}) is None


@pytest.mark.parametrize('text', ['100', '-3', 'high', '5.5'])
def test_if_the_rt_priority_is_not_1_to_99_then_expect_an_error_naming_it(text):
    with pytest.raises(OrthosisError, match=f"ORTHOSIS_RT_PRIORITY='{re.escape(text)}'"):
        request_rt_priority({'ORTHOSIS_RT_PRIORITY': text})
