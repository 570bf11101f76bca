# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""The bag_recorder node as its own process: clean close on SIGINT/SIGTERM, SIGKILL safety."""

import contextlib
from pathlib import Path
import signal
import subprocess
import sys
import time

from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
import numpy as np
from orthosis_ntsm.bag.reader import bag_info
from orthosis_ntsm.bag.reader import read_series
from orthosis_ntsm.cli.recover import recover
from orthosis_ntsm.errors import BagError
import pytest
from rosbags.highlevel import AnyReader
import yaml

rclpy = pytest.importorskip('rclpy')
from rclpy.context import Context  # noqa: E402, I100
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from rclpy.qos import ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parent.parent
TIMEOUT = 20.0
N = 300


class Publishers:
    """In-process publishers on the recorder's domain."""

    def __init__(self, domain_id: int, namespace: str = '') -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node('test_publishers', namespace=namespace or '/', context=self.context)
        self.states = self.node.create_publisher(
            JointState, 'joint_states',
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self.command = self.node.create_publisher(
            Float64, 'current_command',
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))

    def wait_matched(self, proc: subprocess.Popen) -> None:
        deadline = time.monotonic() + TIMEOUT
        while (self.states.get_subscription_count() == 0
               or self.command.get_subscription_count() == 0):
            assert proc.poll() is None, 'recorder died'
            assert time.monotonic() < deadline, 'recorder never subscribed'
            time.sleep(0.01)

    def publish(self, i: int) -> None:
        msg = JointState(name=['knee'], position=[float(i)], velocity=[0.0], effort=[0.0])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.states.publish(msg)
        self.command.publish(Float64(data=float(i)))

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def start_recorder(env: dict, out: Path, *args: str) -> subprocess.Popen:
    env = dict(env, PYTHONPATH=str(REPO))
    return subprocess.Popen(
        [sys.executable, '-m', 'orthosis_ntsm.nodes.recorder', '-o', str(out), *args],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@contextlib.contextmanager
def recording(ros_env: dict, out: Path, *args: str, namespace: str = ''):
    """Start a recorder and the test publishers, matched; kill what is left at the end."""
    proc = start_recorder(ros_env, out, *args)
    pubs = Publishers(int(ros_env['ROS_DOMAIN_ID']), namespace)
    try:
        pubs.wait_matched(proc)
        yield proc, pubs
    finally:
        pubs.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def wait_recorded(out: Path, topic: str, count: int, proc: subprocess.Popen) -> None:
    """Wait until the unfinished bag on disk holds count messages of topic."""
    deadline = time.monotonic() + TIMEOUT
    while True:
        assert proc.poll() is None, f'recorder died: {proc.stdout.read()}'
        try:
            if bag_info(out).counts.get(topic, 0) >= count:
                return
        except BagError:
            pass
        assert time.monotonic() < deadline, f'{topic}: fewer than {count} messages recorded'
        time.sleep(0.05)


def stop(proc: subprocess.Popen, sig: int) -> str:
    proc.send_signal(sig)
    output, _ = proc.communicate(timeout=TIMEOUT)
    return output


@pytest.mark.slow
@pytest.mark.parametrize('sig, storage, namespace', [
    (signal.SIGINT, 'mcap', ''),
    (signal.SIGTERM, 'sqlite3', '/rehab'),
])
def test_clean_close_on_signal(ros_env, tmp_path: Path, sig: int, storage: str,
                               namespace: str) -> None:
    out = tmp_path / 'bag'
    args = ['-s', storage] + (['--ros-args', '-r', f'__ns:={namespace}'] if namespace else [])
    with recording(ros_env, out, *args, namespace=namespace) as (proc, pubs):
        for i in range(N):
            pubs.publish(i)
        wait_recorded(out, f'{namespace}/current_command', N, proc)
        wait_recorded(out, f'{namespace}/joint_states', N, proc)
        output = stop(proc, sig)
    assert proc.returncode == 0, output
    info = bag_info(out)
    assert info.complete and info.storage == storage
    assert info.counts == {f'{namespace}/joint_states': N, f'{namespace}/current_command': N}
    assert 'transient_local' in info.qos[f'{namespace}/current_command']
    assert 'reliable' in info.qos[f'{namespace}/joint_states']
    with AnyReader([out]) as reader:
        got = {}
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            got.setdefault(conn.topic, []).append(
                msg.data if conn.msgtype == 'std_msgs/msg/Float64' else msg.position[0])
    assert got[f'{namespace}/current_command'] == [float(i) for i in range(N)]
    assert got[f'{namespace}/joint_states'] == [float(i) for i in range(N)]
    if storage == 'mcap':
        with (out / 'bag.mcap').open('rb') as stream:
            reader = make_reader(stream, validate_crcs=True)
            assert sum(1 for _ in reader.iter_messages()) == 2 * N
        assert chunk_compressions(out / 'bag.mcap') == {'zstd'}  # the default


@pytest.mark.slow
@pytest.mark.parametrize('compression', ['none', 'zstd'])
def test_sigkill_keeps_data_up_to_one_second_before(ros_env, tmp_path: Path,
                                                    compression: str) -> None:
    out = tmp_path / 'bag'
    proc = start_recorder(ros_env, out, '--compression', compression, 'current_command')
    pubs = Publishers(int(ros_env['ROS_DOMAIN_ID']))
    try:
        deadline = time.monotonic() + TIMEOUT
        while pubs.command.get_subscription_count() == 0:
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.01)
        start = time.monotonic()
        sent_ns = []
        i = 0
        while time.monotonic() - start < 2.5:  # 1 kHz for 2.5 s, then the kill
            pubs.command.publish(Float64(data=float(i)))
            sent_ns.append(time.time_ns())
            i += 1
            time.sleep(max(0.0, start + i * 1e-3 - time.monotonic()))
        kill_ns = time.time_ns()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=TIMEOUT)
    finally:
        pubs.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    data = read_series(out, ['current_command'])['current_command'].fields['data']
    assert np.array_equal(data, np.arange(len(data), dtype=float))
    sent_before = sum(1 for t in sent_ns if t <= kill_ns - 1e9)
    assert len(data) >= sent_before
    assert chunk_compressions(out / 'bag.mcap') == {'' if compression == 'none' else 'zstd'}
    whole = recover(out, tmp_path / 'whole')
    assert whole.complete and whole.counts == {'/current_command': len(data)}
    assert np.array_equal(
        read_series(tmp_path / 'whole', ['current_command'])['current_command'].fields['data'],
        data)
    assert chunk_compressions(tmp_path / 'whole' / 'whole.mcap') == \
        chunk_compressions(out / 'bag.mcap')


def chunk_compressions(file: Path) -> set[str]:
    """Return the compressions of the complete chunks of an MCAP file (the mcap library)."""
    found = set()
    with file.open('rb') as stream:
        try:
            for record in StreamReader(stream, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    found.add(record.compression)
        except EndOfFile:  # an unfinished file ends inside a record
            pass
    return found


def test_channels_carry_the_type_hash_ros_reports(ros_env, tmp_path: Path) -> None:
    # rosbag2 Jazzy writes MCAP channel metadata topic_type_hash: RIHS01_<hex>, the hash the
    # publishers report in the graph (ros2 topic info -v), and type_description_hash in
    # metadata.yaml.
    out = tmp_path / 'bag'
    with recording(ros_env, out) as (proc, pubs):
        reported = {topic: str(pubs.node.get_publishers_info_by_topic(topic)[0].topic_type_hash)
                    for topic in ('/joint_states', '/current_command')}
        pubs.publish(0)
        wait_recorded(out, '/current_command', 1, proc)
        wait_recorded(out, '/joint_states', 1, proc)
        output = stop(proc, signal.SIGINT)
    assert proc.returncode == 0, output
    assert all(value.startswith('RIHS01_') for value in reported.values()), reported
    with (out / 'bag.mcap').open('rb') as stream:
        channels = make_reader(stream).get_summary().channels.values()
        written = {ch.topic: ch.metadata.get('topic_type_hash') for ch in channels}
    assert written == reported
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert {t['topic_metadata']['name']: t['topic_metadata']['type_description_hash']
            for t in meta['topics_with_message_count']} == reported
    assert bag_info(out).type_hashes == reported


def test_progress_is_the_slowest_topic_s_newest_log_time(ros_env, tmp_path: Path) -> None:
    # recorder_progress (what a lock-step simulator paces itself by, and the runner's end
    # wait) carries the oldest of the per-step topics' newest log times (here joint_states
    # and current_command), and moves only when something new was written.
    from orthosis_ntsm.nodes.recorder import BagRecorder
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    pubs = Publishers(int(ros_env['ROS_DOMAIN_ID']))
    recorder = BagRecorder(context=pubs.context, parameter_overrides=[
        rclpy.parameter.Parameter('output', value=str(tmp_path / 'bag'))])
    progress: list[int] = []
    pubs.node.create_subscription(
        Clock, 'recorder_progress',
        lambda m: progress.append(m.clock.sec * 10**9 + m.clock.nanosec), 10)
    executor = SingleThreadedExecutor(context=pubs.context)
    executor.add_node(recorder)
    executor.add_node(pubs.node)

    def spin_until(condition) -> None:
        deadline = time.monotonic() + TIMEOUT
        while not condition():
            assert time.monotonic() < deadline, 'timed out'
            executor.spin_once(timeout_sec=0.05)

    spin_until(lambda: pubs.states.get_subscription_count() > 0
               and pubs.command.get_subscription_count() > 0)
    assert progress == []                        # nothing written, nothing announced
    for i in range(20):
        pubs.publish(i)
    spin_until(lambda: sum(recorder._writer.counts.values()) == 40
               and progress and progress[-1] == min(recorder._progress.newest.values()))
    announced = len(progress)
    for _ in range(5):                            # nothing new: no new progress
        executor.spin_once(timeout_sec=0.02)
    assert len(progress) == announced
    executor.shutdown()
    recorder.close()
    recorder.destroy_node()
    pubs.close()
    with AnyReader([tmp_path / 'bag']) as reader:
        newest, count = {}, 0
        for connection, t, _data in reader.messages():
            newest[connection.topic] = max(t, newest.get(connection.topic, t))
            count += 1
    assert count == 40 and progress[-1] == min(newest.values())
    assert progress[-1] < max(newest.values())   # current_command's last came after


def test_a_gap_in_the_joint_states_is_said_at_once_and_in_the_summary(ros_env, tmp_path):
    # Joint states stamped 1 ms apart, then 50 ms skipped (lost before the recorder took
    # them, or never sent): a hand-run recorder says so, not only a later check of the bag.
    from builtin_interfaces.msg import Time as TimeMsg
    out = tmp_path / 'bag'
    with recording(ros_env, out) as (proc, pubs):
        stamps_ms = list(range(1000, 1020)) + list(range(1070, 1090))
        for ms in stamps_ms:
            msg = JointState(name=['knee'], position=[0.5], velocity=[0.0], effort=[0.0])
            msg.header.stamp = TimeMsg(sec=ms // 1000, nanosec=(ms % 1000) * 1_000_000)
            pubs.states.publish(msg)
        wait_recorded(out, '/joint_states', len(stamps_ms), proc)
        output = stop(proc, signal.SIGINT)
    assert proc.returncode == 0, output
    assert 'no message stamped for 0.051 s before 1.070 s' in output, output
    assert '/joint_states: 1 gaps over 10 ms (longest 0.051 s)' in output, output
