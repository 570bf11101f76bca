# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
Subscriptions that take every message waiting, not just the one the executor announced.

The EventsExecutor takes as many messages as the middleware reported events for, and
under load Fast DDS reports fewer than arrived. The rest then wait in the reader until
the next message comes: a recorder loses the last ones of a run (seen: the last 23
joint_states of a loaded 3 s lock-step run), and a lock-step node answers one message
late. A draining subscription's callback runs once per message, in arrival order, for
every message in the reader.
"""

from __future__ import annotations

from typing import Any, Callable

from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription


def drain(subscription: Subscription, callback: Callable[..., None],
          with_info: bool = False) -> int:
    """
    Call ``callback(msg)`` for every message ``subscription`` holds; return how many.

    With ``with_info`` the callback gets ``(msg, info)``: rmw's message info, a dict with
    ``received_timestamp`` and ``source_timestamp`` [ns, wall clock].
    """
    count = 0
    try:
        handle = subscription.handle
        with handle:
            take, msg_type, raw = handle.take_message, subscription.msg_type, subscription.raw
            while (taken := take(msg_type, raw)) is not None:
                if with_info:
                    callback(taken[0], taken[1])
                else:
                    callback(taken[0])
                count += 1
    except InvalidHandle:
        pass   # destroyed meanwhile
    return count


def create_draining_subscription(node: Node, msg_type: type, topic: str,
                                 callback: Callable[..., None], qos: QoSProfile | int,
                                 raw: bool = False, with_info: bool = False,
                                 **options: Any) -> Subscription:
    """
    Return ``node.create_subscription(...)`` whose callback also drains the reader.

    With ``with_info`` the callback gets ``(msg, info)`` (see :func:`drain`); ``options``
    go to ``create_subscription`` (e.g. ``qos_overriding_options``).
    """
    subscription: Subscription | None = None

    if with_info:
        def on_message(msg: Any, info: Any) -> None:
            callback(msg, info)
            drain(subscription, callback, True)
    else:
        def on_message(msg: Any) -> None:
            callback(msg)
            drain(subscription, callback)

    subscription = node.create_subscription(msg_type, topic, on_message, qos, raw=raw,
                                            **options)
    return subscription


class _TakenByHand(CallbackGroup):
    """A callback group no executor runs: its node takes the messages itself."""

    def can_execute(self, entity: Any) -> bool:
        """Return False: never waited on, never run."""
        return False

    def beginning_execution(self, entity: Any) -> bool:
        """Return False: never run."""
        return False

    def ending_execution(self, entity: Any) -> None:
        """Nothing to end."""


def create_taken_subscription(node: Node, msg_type: type, topic: str,
                              qos: QoSProfile | int, raw: bool = False) -> Subscription:
    """
    Return a subscription that no executor waits on or runs; take from it with :func:`take_all`.

    For a node that takes every reader at once on a timer of its own, such as the recorder:
    the executor's wait then holds no subscription (nor its QoS event handlers, so an
    incompatible QoS is not logged), and no callback runs per message.
    """
    return node.create_subscription(msg_type, topic, lambda *_: None, qos, raw=raw,
                                    callback_group=_TakenByHand())


def take_all(subscription: Subscription) -> list[tuple[Any, dict]]:
    """Return every message ``subscription`` holds with its info, in arrival order."""
    taken_all: list[tuple[Any, dict]] = []
    try:
        with subscription.handle:
            take, msg_type, raw = (subscription.handle.take_message, subscription.msg_type,
                                   subscription.raw)
            while (taken := take(msg_type, raw)) is not None:
                taken_all.append(taken)
    except InvalidHandle:
        pass   # destroyed meanwhile
    return taken_all
