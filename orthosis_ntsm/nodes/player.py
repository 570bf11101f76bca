# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
``orthosis_play``: republish a bag's messages with their recorded timing (ros2 bag play).

Messages go out as the recorded CDR bytes (no decode and re-encode), each topic with the
QoS its publishers offered when it was recorded (from the bag's metadata), at the recorded
log-time spacing divided by ``--rate``. With ``--clock`` the player publishes ``/clock``
(and leaves a recorded ``/clock`` out) just before each message that moves time on: to the
message's header stamp when it has one, else to its log time; a topic stamped ahead of its
log times (setpoints published ahead, ``clock_topics``) does not move it. So nodes with
``use_sim_time`` run on the recorded sim time, and a lock-step controller sees the
joint state for a tick stamped with the tick's time, as with the simulator (ros2 bag play
uses the log time instead). Change a controller's gains meanwhile with
``ros2 param set``. ``--wait-for TOPIC`` holds playback until those topics have a
subscriber, so nothing is published into the void. Each option is also a ROS parameter of
the node (:data:`orthosis_ntsm.core.node_params.PLAYER_PARAMS`).
"""

from __future__ import annotations

import argparse
import importlib
import os
import struct
import sys
import threading
import time
from typing import Any, Iterable, Sequence

from rosbags.typesys import get_typestore, Stores
import yaml

from orthosis_ntsm.bag.reader import bag_info, iter_raw
from orthosis_ntsm.errors import BagError, OrthosisError
from orthosis_ntsm.ros.env import node_profile
from orthosis_ntsm.core.node_params import PLAYER_PARAMS
from orthosis_ntsm.core.topics import CLOCK
from orthosis_ntsm.core.topics import PLAYER_NODE

Message = tuple[str, str, int, bytes]
CLOCK_STEP_NS = 1
"""With --clock, /clock goes out before a message whose time is later than the last."""
_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

_HISTORY = {'keep_last': 'KEEP_LAST', 'keep_all': 'KEEP_ALL', '1': 'KEEP_LAST',
            '2': 'KEEP_ALL'}
_RELIABILITY = {'reliable': 'RELIABLE', 'best_effort': 'BEST_EFFORT', '1': 'RELIABLE',
                '2': 'BEST_EFFORT'}
_DURABILITY = {'transient_local': 'TRANSIENT_LOCAL', 'volatile': 'VOLATILE',
               '1': 'TRANSIENT_LOCAL', '2': 'VOLATILE'}


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser (ROS arguments are passed on to rclpy)."""
    parser = argparse.ArgumentParser(
        prog=PLAYER_NODE,
        description='Republish a rosbag2 bag (MCAP or sqlite3) with its recorded timing '
                    'and QoS, as ros2 bag play does; --clock publishes /clock for nodes '
                    'with use_sim_time.',
        epilog='Each option is also a ROS parameter (--ros-args -p name:=value or '
               '--params-file FILE); an option given here wins.')
    parser.add_argument('bag', metavar='BAG', help='bag folder or bare .mcap/.db3 file')
    parser.add_argument('--rate', type=float, help='playback speed factor (default 1.0)')
    parser.add_argument('--clock', action='store_true', default=None,
                        help='publish /clock: header stamps of stamped messages, else log time')
    parser.add_argument('--topics', nargs='+', metavar='T',
                        help='play only these topics (default: all)')
    parser.add_argument('--loop', action='store_true', default=None,
                        help='start again at the end')
    parser.add_argument('--start', type=float, metavar='S',
                        help='skip the first S seconds of the bag')
    parser.add_argument('--wait-for', nargs='+', metavar='TOPIC',
                        help='wait until each of these played topics (or /clock with --clock) '
                             'has a subscriber')
    return parser


def overrides(args: argparse.Namespace) -> list:
    """Return the rclpy parameter overrides of the options given on the command line."""
    from rclpy.parameter import Parameter

    given = {spec.name: getattr(args, spec.name) for spec in PLAYER_PARAMS}
    return [Parameter(name, value=list(value) if isinstance(value, list) else value)
            for name, value in given.items() if value is not None]


def load_messages(bag: str, topics: Iterable[str] | None = None, start: float = 0.0,
                  clock: bool = False) -> list[Message]:
    """Return the messages to play: (topic, type, log time [ns], CDR), in log-time order."""
    if start < 0.0:
        raise OrthosisError(f'--start must be >= 0 s, got {start:g}')
    messages = list(iter_raw(bag, None if topics is None else list(topics)))
    if clock:
        messages = [m for m in messages if m[0] != CLOCK]
    if not messages:
        raise BagError(f'{bag}: nothing to play')
    first = messages[0][2]
    cut = first + int(round(start * 1e9))
    messages = [m for m in messages if m[2] >= cut]
    if not messages:
        raise BagError(f'{bag}: empty time range: the bag ends before --start {start:g} s')
    return messages


def offered_qos(text: str) -> dict[str, Any] | None:
    """
    Return history, depth, reliability and durability offered when the topic was recorded.

    With several publishers the weakest guarantee wins (best effort over reliable,
    volatile over transient local), as ros2 bag play adapts. None when nothing was recorded.
    """
    if not text:
        return None
    try:
        profiles = yaml.safe_load(text)
    except yaml.YAMLError:
        return None
    if not isinstance(profiles, list) or not profiles:
        return None
    chosen: dict[str, Any] = {'history': 'KEEP_LAST', 'depth': 0, 'reliability': 'RELIABLE',
                              'durability': 'TRANSIENT_LOCAL'}
    for profile in profiles:
        if not isinstance(profile, dict):
            continue
        if _HISTORY.get(str(profile.get('history', '')).lower()) == 'KEEP_ALL':
            chosen['history'] = 'KEEP_ALL'
        depth = profile.get('depth')
        if isinstance(depth, int) and not isinstance(depth, bool):
            chosen['depth'] = max(chosen['depth'], depth)
        if _RELIABILITY.get(str(profile.get('reliability', '')).lower()) == 'BEST_EFFORT':
            chosen['reliability'] = 'BEST_EFFORT'
        if _DURABILITY.get(str(profile.get('durability', '')).lower()) != 'TRANSIENT_LOCAL':
            chosen['durability'] = 'VOLATILE'
    chosen['depth'] = chosen['depth'] or 10
    return chosen


def has_header(msgtype: str) -> bool:
    """Return whether messages of ``msgtype`` start with a std_msgs/Header."""
    try:
        fields = _TYPESTORE.fielddefs[msgtype][1]
    except KeyError:
        return False
    return bool(fields) and fields[0][0] == 'header'


def header_stamp_ns(data: bytes) -> int | None:
    """Return header.stamp [ns] of a CDR message that starts with a Header."""
    if len(data) < 12:
        return None
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def message_class(msgtype: str) -> type:
    """Return the Python class of ``pkg/msg/Name``; raise BagError when it is not installed."""
    package, _, name = msgtype.split('/', 2) if msgtype.count('/') == 2 else ('', '', '')
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError, ValueError):
        raise BagError(f'message type {msgtype!r} is not installed') from None


def _run(args: argparse.Namespace, ros_args: list[str]) -> int:
    """Play the bag; return the exit code."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from orthosis_ntsm.ros import params as ros_params

    profile_warning = node_profile(os.environ)
    rclpy.init(args=ros_args)
    node = None
    try:
        node = Node(PLAYER_NODE, parameter_overrides=overrides(args))
        values = ros_params.declare(node, PLAYER_PARAMS)
        ros_params.ParameterGate(node, PLAYER_PARAMS)
        rate, clock, wait_for = float(values['rate']), bool(values['clock']), values['wait_for']
        messages = load_messages(args.bag, values['topics'] or None, float(values['start']),
                                 clock)
        info = bag_info(args.bag)
        topics = {topic: msgtype for topic, msgtype, _, _ in messages}
        missing = [t for t in wait_for if not (clock and t == CLOCK) and not any(
            x == t or x.lstrip('/') == t.lstrip('/') for x in topics)]
        if missing:
            raise OrthosisError(f'--wait-for {missing[0]}: not a played topic of {args.bag}')

        def profile(topic: str) -> QoSProfile:
            offered = offered_qos(info.qos.get(topic, ''))
            if offered is None:
                return QoSProfile(depth=10)
            return QoSProfile(history=getattr(HistoryPolicy, offered['history']),
                              depth=offered['depth'],
                              reliability=getattr(ReliabilityPolicy, offered['reliability']),
                              durability=getattr(DurabilityPolicy, offered['durability']))

        if profile_warning is not None:
            node.get_logger().warning(profile_warning)
        publishers = {topic: node.create_publisher(message_class(msgtype), topic,
                                                   profile(topic))
                      for topic, msgtype in topics.items()}
        clock_pub = node.create_publisher(Clock, CLOCK, QoSProfile(depth=10)) if clock else None
        stop = threading.Event()
        for topic in wait_for:
            pub = clock_pub if clock and topic == CLOCK else next(
                p for t, p in publishers.items()
                if t == topic or t.lstrip('/') == topic.lstrip('/'))
            while rclpy.ok() and pub.get_subscription_count() == 0:
                stop.wait(0.01)
        node.get_logger().info(f'playing {len(messages)} messages of {len(topics)} topics '
                               f'from {args.bag} at rate {rate:g}')
        while rclpy.ok():
            _play_once(messages, publishers, clock_pub, rate, Clock)
            if not values['loop']:
                break
        for pub in publishers.values():
            pub.wait_for_all_acked(Duration(seconds=1.0))
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


AHEAD_LIMIT_NS = 20_000_000
"""A topic stamped this much [ns] ahead of its log times (median) is published ahead."""


def clock_topics(messages: Sequence[Message]) -> dict[str, bool]:
    """
    Return ``{topic: True}`` for the topics whose header stamps drive ``--clock``.

    A stamped topic drives it unless its stamps run ahead of its log times, as setpoints a
    trajectory publishes ahead of the clock do (``lead``): their stamps would move the
    clock past the states. Other topics move it by log time only when nothing is stamped.
    """
    leads: dict[str, list[int]] = {}
    types = {topic: msgtype for topic, msgtype, _, _ in messages}
    for topic, msgtype, log_ns, data in messages:
        if has_header(msgtype) and len(leads.setdefault(topic, [])) < 1000:
            stamp = header_stamp_ns(data)
            if stamp is not None:
                leads[topic].append(stamp - log_ns)
    driving = {topic for topic, values in leads.items()
               if values and sorted(values)[len(values) // 2] <= AHEAD_LIMIT_NS}
    return {topic: topic in driving for topic in types}


def _play_once(messages: Sequence[Message], publishers: dict, clock_pub, rate: float,
               clock_type: type) -> None:
    """Publish every message at its recorded time, scaled by rate."""
    import rclpy
    from builtin_interfaces.msg import Time

    first = messages[0][2]
    start = time.monotonic()
    last_clock = -CLOCK_STEP_NS
    stamped = clock_topics(messages)
    for topic, msgtype, log_ns, data in messages:
        due = start + (log_ns - first) * 1e-9 / rate
        while True:
            wait = due - time.monotonic()
            if wait <= 0.0:
                break
            time.sleep(min(wait, 0.05))
            if not rclpy.ok():
                return
        if clock_pub is not None:
            now_ns = header_stamp_ns(data) if stamped[topic] else log_ns
            if now_ns is not None and now_ns - last_clock >= CLOCK_STEP_NS:
                last_clock = now_ns
                clock_pub.publish(clock_type(clock=Time(sec=now_ns // 1_000_000_000,
                                                        nanosec=now_ns % 1_000_000_000)))
        publishers[topic].publish(bytes(data))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse our arguments, hand the rest (``--ros-args ...``) to rclpy."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if '--ros-args' in argv:
        index = argv.index('--ros-args')
        argv, ros_args = argv[:index], argv[index:]
    args = build_parser().parse_args(argv)
    try:
        return _run(args, [PLAYER_NODE] + ros_args)
    except OrthosisError as exc:
        print(f'{PLAYER_NODE}: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
