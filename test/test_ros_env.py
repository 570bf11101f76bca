# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""The environment of the package's ROS processes: loopback discovery, DDS profile, priority."""

from pathlib import Path
import re
import subprocess
import sys
from xml.etree import ElementTree

import pytest

from orthosis_ntsm.errors import OrthosisError
from orthosis_ntsm.ros_env import FASTDDS_PROFILE
from orthosis_ntsm.ros_env import localhost_env
from orthosis_ntsm.ros_env import node_profile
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


def test_if_a_node_starts_on_localhost_discovery_then_expect_our_profile_and_no_warning():
    environ = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    assert node_profile(environ) is None
    assert environ['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(FASTDDS_PROFILE)


@pytest.mark.parametrize('environ', [
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'FASTRTPS_DEFAULT_PROFILES_FILE': '/x.xml'},
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}, {}])
def test_if_a_node_runs_without_our_profile_then_expect_it_left_so_and_a_warning(environ):
    before = dict(environ)
    warning = node_profile(environ)
    assert environ == before       # a wider range keeps the middleware's default transports
    assert 'shared memory' in warning and str(FASTDDS_PROFILE) in warning
    assert environ.get('FASTRTPS_DEFAULT_PROFILES_FILE', 'unset') in warning


def test_if_the_profile_is_read_then_expect_user_data_on_udp_loopback_only():
    ns = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    participant = ElementTree.parse(FASTDDS_PROFILE).find('p:participant', ns)
    locators = participant.findall('p:rtps/p:defaultUnicastLocatorList/p:locator/*', ns)
    assert [(loc.tag.split('}')[1], loc.findtext('p:address', namespaces=ns))
            for loc in locators] == [('udpv4', '127.0.0.1')]


def test_if_a_process_locks_its_memory_then_expect_touched_pages_locked_or_a_clear_reason():
    script = ('from orthosis_ntsm.ros_env import lock_memory\n'
              'locked, what = lock_memory()\n'
              'block = bytearray(4 << 20)\n'   # touched after the lock: counted as locked
              'kib = [int(line.split()[1]) for line in open("/proc/self/status")\n'
              '       if line.startswith("VmLck:")][0]\n'
              'print(locked, kib, what)\n')
    out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).resolve().parent.parent).stdout
    locked, kib, what = out.split(' ', 2)
    if locked == 'True':
        assert int(kib) >= 4096 and 'mlockall' in what
    else:                          # no CAP_IPC_LOCK: the node runs on and says why
        assert int(kib) == 0 and 'memory not locked' in what and 'memlock' in what
