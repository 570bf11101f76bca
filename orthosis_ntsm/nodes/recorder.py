# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The ``bag_recorder`` node: record topics into a crash-safe rosbag2 bag (rosbags).

- Records the topic contract (:data:`orthosis_ntsm.core.topics.CONTRACT`) or the names in the
  ``topics`` parameter. Names are resolved like any node's, so a namespace or remapping
  moves them; the bag holds the resolved names.
- Subscribes to each topic once a publisher appears (graph polled every ``poll_period``),
  serialized: the CDR bytes go to the bag as received. No callback per message: every
  10 ms (a TickingExecutor) it takes all each reader holds and writes one batch per topic;
  closing writes what the readers still hold. Timers and services: every 0.1 s.
- QoS: the subscription is compatible with every publisher found (best effort if any
  publisher is best effort, transient local only if all are; keep last ``depth``); the
  publishers' offered QoS profiles are stored in the bag's metadata, with the type hash
  (RIHS01) the first publisher reports, as rosbag2 Jazzy stores them.
- ``compression``: zstd (default) per MCAP chunk (doc/recording.md); sqlite3 is not.
- Log time is each message's own receive time (rmw's ``received_timestamp``), on the
  node's clock: wall time, or with ``use_sim_time`` the sim time of the newest /clock
  received before it (before any, the node's clock; before sim time starts, the first
  /clock), never going back within a topic (:mod:`orthosis_ntsm.bag.log_time`). The MCAP
  publish time is the publisher's send time (``source_timestamp``). Header stamps stay in
  the messages; the scorer aligns by them.
- Crash safety: :mod:`orthosis_ntsm.bag.writer`; a steady timer also flushes every
  ``flush_period`` when traffic stops.
- Progress: every 10 ms, on ``recorder_progress`` when it moved and a reader is matched, the
  slowest per-step topic (:class:`orthosis_ntsm.bag.log_time.StepProgress`), which a lock-step
  simulator (``recorder_lead > 0``) and the runner's end wait wait on, so none is lost.
- SIGINT and SIGTERM (handled by :func:`orthosis_ntsm.ros.node_main.run`) end the spin;
  the bag is then closed completely (summary, footer, metadata.yaml).
"""

from __future__ import annotations

import argparse
from datetime import datetime
import sys
from typing import Any, Callable, Sequence

from orthosis_ntsm.bag.cdr import encode_clock
from orthosis_ntsm.bag.check import GapCounter
from orthosis_ntsm.bag.check import REALTIME_MAX_GAP
from orthosis_ntsm.bag.log_time import clock_sim_ns
from orthosis_ntsm.bag.log_time import ReceiveClock
from orthosis_ntsm.bag.log_time import StepProgress
from orthosis_ntsm.bag.playback import header_stamp_ns
from orthosis_ntsm.bag.writer import BagWriter
from orthosis_ntsm.core.command import MESSAGE_TYPES
from orthosis_ntsm.core.param_sets import RecorderParams
from orthosis_ntsm.core.params import COMPRESSIONS
from orthosis_ntsm.core.params import RECORDER_PARAMS
from orthosis_ntsm.core.params import STORAGES
from orthosis_ntsm.core.topics import CONTRACT
from orthosis_ntsm.core.topics import CURRENT_COMMAND
from orthosis_ntsm.core.topics import JOINT_STATES
from orthosis_ntsm.core.topics import RECORDER_NODE
from orthosis_ntsm.core.topics import RECORDER_PROGRESS
from orthosis_ntsm.errors import BagError
from orthosis_ntsm.ros import node_main as ros_node_main
from orthosis_ntsm.ros import param_gate
from orthosis_ntsm.ros.drain import create_taken_subscription
from orthosis_ntsm.ros.drain import take_all
from orthosis_ntsm.ros.interfaces import compatible_qos
from orthosis_ntsm.ros.interfaces import message_class
from orthosis_ntsm.ros.interfaces import recorded_qos
from orthosis_ntsm.ros.node_main import TickingExecutor
from orthosis_ntsm.ros.qos import PROGRESS_QOS
from rclpy.clock import Clock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg

BATCH_PERIOD = 0.01
"""The recorder takes its messages in batches every 10 ms (see TickingExecutor)."""


def default_output() -> str:
    """Return a new bag folder name from the local time, like ros2 bag record."""
    return datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S_%f')


class BagRecorder(Node):
    """Record the contract's topics (or a given list) into a rosbag2 bag."""

    def __init__(self, node_name: str = RECORDER_NODE, **kwargs: Any) -> None:
        """Declare the parameters, open the bag and start watching the graph."""
        super().__init__(node_name, **kwargs)
        params = param_gate.declare_params(self, RecorderParams)
        self._gate = param_gate.ParameterGate(self, RecorderParams)
        storage, poll, flush = params.storage, params.poll_period, params.flush_period
        self._wanted = [self.resolve_topic_name(name) for name in params.topics]
        self._writer = BagWriter(params.output or default_output(), storage, flush_period=flush,
                                 fsync=params.fsync, compression=params.compression
                                 if storage == 'mcap' else 'none')
        self._writer.open()
        self._readers: dict[str, tuple[Any, Callable[[list], None]]] = {}
        """Resolved topic -> (its serialized subscription, the function writing a batch)."""
        self._skipped: set[str] = set()
        self._receive_clock = ReceiveClock(bool(self.get_parameter('use_sim_time').value))
        self._clock_reader: Any = None
        if self._receive_clock.sim_time and '/clock' not in self._wanted:
            self._clock_reader = create_taken_subscription(self, ClockMsg, '/clock',
                                                           compatible_qos([]), raw=True)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._poll_timer = self.create_timer(poll, self.discover, clock=steady)
        self._flush_timer = self.create_timer(flush, self._writer.flush, clock=steady)
        self._progress = StepProgress(self._receive_clock.sim_time)   # recorder_progress
        self._joint_states = self.resolve_topic_name(JOINT_STATES)
        self._gaps = GapCounter(round(REALTIME_MAX_GAP * 1e9))
        """The stretches the joint states' stamps skip (lost or never sent)."""
        self._progress_ns: int | None = None
        self._progress_pub = self.create_publisher(ClockMsg, RECORDER_PROGRESS, PROGRESS_QOS)
        self._progress_timer = self.create_timer(BATCH_PERIOD, self.take_and_report,
                                                 clock=steady)
        self.get_logger().info(f'recording {self._wanted} to {self._writer.path} ({storage}, '
                               f'compression {self._writer.compression})')
        self.discover()

    @property
    def bag_path(self) -> str:
        """Return the bag folder being written."""
        return str(self._writer.path)

    @property
    def recorded_topics(self) -> list[str]:
        """Return the resolved names of the topics subscribed so far."""
        return list(self._readers)

    def discover(self) -> None:
        """Subscribe to each wanted topic that has a publisher and no subscription yet."""
        for topic in self._wanted:
            if topic in self._readers or topic in self._skipped:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if infos:
                self._subscribe(topic, infos)

    def _subscribe(self, topic: str, infos: Sequence[Any]) -> None:
        msgtype = infos[0].topic_type
        expected = CONTRACT.get(topic) or next(
            (t for name, t in CONTRACT.items() if self.resolve_topic_name(name) == topic), None)
        command_form = (topic == self.resolve_topic_name(CURRENT_COMMAND)
                        and msgtype in MESSAGE_TYPES.values())   # command_message
        if expected and msgtype != expected and not command_form:
            self.get_logger().warn(f'{topic} has type {msgtype}, the contract says {expected}')
        try:
            cls = message_class(msgtype)
        except BagError as err:
            self.get_logger().error(f'cannot record {topic}: {err}')
            self._skipped.add(topic)
            return
        profiles = [info.qos_profile for info in infos]
        reported = str(infos[0].topic_type_hash)
        conn = self._writer.add_topic(topic, msgtype, [recorded_qos(p) for p in profiles],
                                      reported if reported.startswith('RIHS') else '')
        writer, receive = self._writer, self._receive_clock
        node_clock = self.get_clock()

        def clock_now() -> int:
            return node_clock.now().nanoseconds
        is_clock = topic == '/clock'
        is_joint_states = topic == self._joint_states

        def write(batch: list[tuple[bytes, dict]]) -> None:
            received = [info['received_timestamp'] for _, info in batch]
            rows = [(data, info.get('source_timestamp') or None)   # MCAP publish_time
                    for data, info in batch]
            if is_clock:
                sims = [clock_sim_ns(d) for d, _ in rows]
                self._progress.clocks([sent for _, sent in rows], sims)
                logs = receive.clock_batch(topic, received, sims)
                self._release_held()
            else:
                if receive.sim_time:   # the clocks received before any message of the batch
                    self._take_clock()
                # before sim time starts, held and logged at the first /clock
                logs, rows = receive.log_batch(topic, received, rows, clock_now)
            if logs:
                writer.write_batch(conn, logs, [d for d, _ in rows], [s for _, s in rows])
                self._progress.wrote(topic, logs[-1], rows[-1][1])
            if is_joint_states:
                for data, _ in rows:
                    self._judge_gap(header_stamp_ns(data))

        subscription = create_taken_subscription(self, cls, topic, compatible_qos(profiles),
                                                 raw=True)
        self._readers[topic] = (subscription, write)
        if is_clock:
            self._clock_reader = subscription
        self.get_logger().info(f'recording {topic} ({msgtype})')

    def _on_clock(self, batch: list[tuple[bytes, dict]]) -> None:
        sims = [clock_sim_ns(data) for data, _ in batch]
        for (_, info), sim in zip(batch, sims):
            self._receive_clock.on_clock(info['received_timestamp'], sim)
        self._progress.clocks([info.get('source_timestamp') or None for _, info in batch], sims)
        self._release_held()

    def _release_held(self, fallback_ns: int | None = None) -> None:
        """Write the messages held for the first /clock, once it came (or at ``fallback_ns``)."""
        for topic, log_ns, (data, sent) in self._receive_clock.release(fallback_ns):
            self._writer.write(topic, log_ns, data, sent)
            self._progress.wrote(topic, log_ns, sent)

    def _take_clock(self) -> None:
        """Take the /clock messages waiting, so a message is mapped by the clocks before it."""
        reader = self._clock_reader
        if reader is not None and (batch := take_all(reader)):
            (self._readers['/clock'][1] if '/clock' in self._readers else self._on_clock)(batch)

    def _take_all(self) -> None:
        """Take what every reader holds and write it, one batch per topic."""
        self._take_clock()
        for subscription, write in self._readers.values():
            if batch := take_all(subscription):
                write(batch)

    def ticking_executor(self) -> TickingExecutor:
        """Return the executor that runs the node, taking every 10 ms with no timer of its own."""
        self._progress_timer.cancel()
        return TickingExecutor(self.take_and_report, context=self.context, pace=BATCH_PERIOD)

    def take_and_report(self) -> None:
        """Take what every reader holds; publish the progress, if it moved, to readers."""
        self._take_all()
        progress = self._progress.at()
        if (progress is not None and progress != self._progress_ns
                and self._progress_pub.get_subscription_count()):   # volatile: none missed
            self._progress_ns = progress
            self._progress_pub.publish(encode_clock(progress))

    def _judge_gap(self, stamp_ns: int | None) -> None:
        """Warn (at most once a second) when the joint states' stamps skip a stretch."""
        gap = None if stamp_ns is None else self._gaps.see(stamp_ns)
        if gap is not None:
            self.get_logger().warning(
                f'{self._joint_states}: no message stamped for {gap / 1e9:.3f} s before '
                f'{stamp_ns / 1e9:.3f} s (lost before the recorder took them, or never '
                f'sent); {self._gaps.gaps} gaps over {REALTIME_MAX_GAP * 1e3:g} ms so far',
                throttle_duration_sec=1.0)

    def close(self) -> str:
        """Write what the subscriptions still hold, close the bag completely; return a summary."""
        self._take_all()
        self._release_held(self.get_clock().now().nanoseconds)
        counts = self._writer.counts
        self._writer.close()
        gaps = self._gaps
        holes = (f'; {self._joint_states}: {gaps.gaps} gaps over {REALTIME_MAX_GAP * 1e3:g} ms '
                 f'(longest {gaps.longest_ns / 1e9:.3f} s)' if gaps.gaps else '')
        return f'closed {self._writer.path}: {sum(counts.values())} messages {counts}{holes}'


def build_parser() -> argparse.ArgumentParser:
    """Return the parser of the node's own options."""
    parser = argparse.ArgumentParser(
        prog=RECORDER_NODE,
        description='Record the orthosis topic contract (or the topics given) into a '
                    'crash-safe rosbag2 bag (MCAP or sqlite3), with serialized '
                    "subscriptions and the publishers' offered QoS in the metadata. "
                    'SIGINT/SIGTERM close the bag completely.',
        epilog='ROS parameters (--ros-args -p name:=value or --params-file FILE): '
               + ', '.join(f'{s.name} [{s.unit or "-"}] default {s.default!r}'
                           for s in RECORDER_PARAMS) + '. Options below override them.')
    parser.add_argument('-o', '--output', help='bag folder to create (default: rosbag2_<time>)')
    parser.add_argument('-s', '--storage', choices=STORAGES,
                        help=f'storage (default {STORAGES[0]})')
    parser.add_argument('--compression', choices=COMPRESSIONS,
                        help=f'MCAP chunk compression (default {COMPRESSIONS[0]})')
    parser.add_argument('topics', nargs='*', help='topics to record (default: the contract)')
    return parser


def overrides(opts: argparse.Namespace) -> list[Parameter]:
    """Return parameter overrides for the command-line options given."""
    params = []
    if opts.output:
        params.append(Parameter('output', Parameter.Type.STRING, opts.output))
    if opts.storage:
        params.append(Parameter('storage', Parameter.Type.STRING, opts.storage))
    if opts.compression:
        params.append(Parameter('compression', Parameter.Type.STRING, opts.compression))
    if opts.topics:
        params.append(Parameter('topics', Parameter.Type.STRING_ARRAY, list(opts.topics)))
    return params


def main(args: Sequence[str] | None = None) -> None:
    """Record until SIGINT or SIGTERM, then close the bag."""
    def close(node: 'BagRecorder') -> None:
        print(f'{RECORDER_NODE}: {node.close()}', file=sys.stderr)

    ros_node_main.run(RECORDER_NODE, lambda opts: BagRecorder(parameter_overrides=overrides(opts)),
                      build_parser().parse_args, args, close,
                      BagRecorder.ticking_executor)


if __name__ == '__main__':
    main()
