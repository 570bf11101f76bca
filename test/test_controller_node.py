# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
The ntsm_controller node, in-process: parameters, ticks, lock-step rule and safety.

Most tests drive the node on sim time: the test publishes /clock, joint_states and
reference itself, so every tick is triggered and awaited explicitly (no sleeps). The
watchdog tests run in real time, with a driver timer feeding joint states at 1 kHz.
"""

from __future__ import annotations

import math
import time
from typing import Callable, Iterator

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import State
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from lifecycle_msgs.srv import GetState
from orthosis_ntsm.core.controller_state import STATE_FIELDS
from orthosis_ntsm.core.law import NtsmLaw
from orthosis_ntsm.core.safety import SafetyState
from orthosis_ntsm.nodes.controller import ControllerNode
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from ros_helpers import keep_and_close
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_msgs.msg import Float64
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool
from trajectory_msgs.msg import JointTrajectory
from trajectory_msgs.msg import JointTrajectoryPoint

pytestmark = pytest.mark.ros

T0 = 1_000_000_000          # sim time of the first tick [ns] (the simulator's time_origin)
PERIOD = 1_000_000          # 1 ms
TIMEOUT = 10.0              # s, generous for a loaded machine


def time_msg(t_ns: int):
    """Return a builtin_interfaces/Time for ``t_ns``."""
    return rclpy.time.Time(nanoseconds=t_ns).to_msg()


class Harness:
    """A controller node plus a driver node that feeds it and records what it publishes."""

    def __init__(self, context: rclpy.Context, sim_time: bool = True,
                 configure: bool = True, **params) -> None:
        # The law reads the fed angle as is: no input filter, and an estimator that gives
        # only the velocity (the default kalman would give the law its own angle estimate).
        overrides = [Parameter('use_sim_time', value=sim_time),
                     Parameter('filter_cutoff_hz', value=0.0),
                     Parameter('velocity_estimator', value='observer'),
                     Parameter('autostart_settle', value=0.0)]
        overrides += [Parameter(name, value=value) for name, value in params.items()]
        self.controller = ControllerNode(context=context, parameter_overrides=overrides)
        self.driver = rclpy.create_node('driver', context=context)
        d = self.driver
        self.state_pub = d.create_publisher(JointState, 'joint_states', 10)
        self.reference_pub = d.create_publisher(JointTrajectory, 'reference', 10)
        self.estop_pub = d.create_publisher(Bool, 'estop', 10)
        self.clock_pub = d.create_publisher(Clock, '/clock', 10)
        self.commands: list[float] = []
        self.states: list[Float64MultiArray] = []
        self.diagnostics: list[DiagnosticArray] = []
        d.create_subscription(Float64, 'current_command',
                              lambda m: self.commands.append(m.data), 100)
        d.create_subscription(Float64MultiArray, 'controller_state', self.states.append, 100)
        d.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 10)
        self.enable_client = d.create_client(SetBool, '/ntsm_controller/enable')
        self.change_client = d.create_client(ChangeState, '/ntsm_controller/change_state')
        self.state_client = d.create_client(GetState, '/ntsm_controller/get_state')
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.controller)
        self.executor.add_node(d)
        if not configure:
            return
        if not params.get('autostart'):
            assert self.transition(Transition.TRANSITION_CONFIGURE), 'configure'
        self.spin_until(lambda: all(pub.get_subscription_count() > 0 for pub in (
            self.state_pub, self.reference_pub, self.estop_pub))
            and self.enable_client.service_is_ready(), 'graph connected')

    def spin_until(self, condition: Callable[[], bool], what: str,
                   timeout: float = TIMEOUT) -> None:
        """Spin until ``condition()`` holds; fail naming ``what`` after ``timeout``."""
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, f'timed out waiting for {what}'
            self.executor.spin_once(timeout_sec=0.05)

    # -- inputs --------------------------------------------------------------------------

    def send_state(self, t_ns: int, position: float = 0.7, velocity: float = 0.0,
                   names: tuple[str, ...] = ('knee',), positions: list | None = None,
                   wait: bool = True) -> None:
        msg = JointState()
        msg.header.stamp = time_msg(t_ns)
        msg.name = list(names)
        msg.position = positions if positions is not None else [position]
        msg.velocity = [velocity] * len(msg.position)
        msg.effort = [0.0] * len(msg.position)
        self.state_pub.publish(msg)
        if wait and 'knee' in names:
            self.spin_until(lambda: self.controller.loop.ticks.state_seen_ns == t_ns,
                            'joint state')

    def send_reference(self, t_ns: int, theta_d: float = 0.75, theta_d_dot: float = 0.0,
                       theta_d_ddot: float = 0.0, wait: bool = True,
                       joint: str = 'knee') -> None:
        msg = JointTrajectory(joint_names=[joint])
        msg.header.stamp = time_msg(t_ns)
        msg.points = [JointTrajectoryPoint(positions=[theta_d], velocities=[theta_d_dot],
                                           accelerations=[theta_d_ddot])]
        self.reference_pub.publish(msg)
        if wait:
            self.spin_until(lambda: self.controller.loop.ticks.reference_seen_ns == t_ns,
                            'reference')

    def send_clock(self, t_ns: int) -> None:
        self.clock_pub.publish(Clock(clock=time_msg(t_ns)))
        self.spin_until(lambda: self.controller.get_clock().now().nanoseconds == t_ns,
                        '/clock')

    def step(self, t_ns: int, position: float = 0.7, theta_d: float = 0.75,
             velocity: float = 0.0) -> float:
        """Feed one lock-step period (state, reference, clock); return its command."""
        count = len(self.commands)
        self.send_state(t_ns, position, velocity)
        self.send_reference(t_ns, theta_d)
        self.send_clock(t_ns)
        self.spin_until(lambda: len(self.commands) > count, f'command of tick {t_ns}')
        self.spin_until(lambda: len(self.states) >= len(self.commands), 'controller_state')
        assert len(self.commands) == count + 1
        return self.commands[-1]

    def enable(self, flag: bool = True) -> SetBool.Response:
        future = self.enable_client.call_async(SetBool.Request(data=flag))
        self.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
        assert future.done(), 'no answer from ~/enable'
        return future.result()

    def call(self, client, request, what: str):
        self.spin_until(client.service_is_ready, what)
        future = client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
        assert future.done(), f'no answer from {what}'
        return future.result()

    def transition(self, transition_id: int) -> bool:
        """Request a lifecycle transition through ``~/change_state``; return its success."""
        request = ChangeState.Request(transition=Transition(id=transition_id))
        return self.call(self.change_client, request, '~/change_state').success

    def lifecycle_state(self) -> str:
        """Return the state ``~/get_state`` reports."""
        return self.call(self.state_client, GetState.Request(), '~/get_state').current_state.label

    def close(self) -> None:
        self.executor.shutdown()
        self.controller.destroy_node()
        self.driver.destroy_node()


@pytest.fixture
def make_harness(rclpy_context: rclpy.Context) -> Iterator[Callable[..., Harness]]:
    yield from keep_and_close(lambda **kwargs: Harness(rclpy_context, **kwargs))


def field(msg: Float64MultiArray, name: str) -> float:
    labels = [dim.label for dim in msg.layout.dim]
    return msg.data[labels.index(name)]


# -- parameters ------------------------------------------------------------------------

def test_every_gain_has_a_descriptor_with_unit_and_range(make_harness):
    node = make_harness(law='p').controller
    gamma_s = node.describe_parameter('gamma_s')
    assert 'eq. (15)' in gamma_s.description
    assert gamma_s.floating_point_range[0].from_value == 1.0
    assert gamma_s.floating_point_range[0].to_value == 2.0
    assert '(1, 2)' in gamma_s.additional_constraints
    kp = node.describe_parameter('kp')
    assert '[A/rad]' in kp.description
    law = node.describe_parameter('law')
    assert 'one of ntsm, pid, pi, pd, p' in law.additional_constraints


def test_out_of_range_rejected_through_the_service_with_reason(make_harness):
    # If a client sets gamma_s = 2 (open bound of eq. (15)) or a negative kp, then the
    # service answers unsuccessful with the reason and the old value stays in force.
    harness = make_harness()
    client = AsyncParameterClient(harness.driver, '/ntsm_controller')
    harness.spin_until(lambda: client.services_are_ready(), 'parameter services')
    for name, value in (('gamma_s', 2.0), ('kp', -1.0), ('law', 'lqr'),
                        ('max_reference_velocity', 40.0)):
        future = client.set_parameters([Parameter(name, value=value)])
        harness.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
        result = future.result().results[0]
        assert not result.successful, name
        assert name in result.reason
    assert harness.controller.get_parameter('gamma_s').value == 1.5
    assert harness.controller.get_parameter('kp').value == 10.0
    assert harness.controller.get_parameter('law').value == 'ntsm'


def test_tick_timing_outside_the_period_rejected_with_reason(make_harness):
    # The wall-clock tick offset and spin must lie inside one control period (1 ms here).
    node = make_harness().controller
    for name in ('tick_offset', 'tick_spin'):
        result = node.set_parameters([Parameter(name, value=1.5e-3)])[0]
        assert not result.successful and name in result.reason and 'period' in result.reason
        assert node.get_parameter(name).value == 0.0
    assert node.set_parameters([Parameter('tick_offset', value=6e-4)])[0].successful
    result = node.set_parameters([Parameter('rate_hz', value=2000.0)])[0]
    assert not result.successful and 'tick_offset' in result.reason   # 0.6 ms >= 0.5 ms
    assert node.get_parameter('rate_hz').value == 1000.0


def test_autostart_cannot_change_at_run_time(make_harness):
    node = make_harness().controller
    result = node.set_parameters([Parameter('autostart', value=True)])[0]
    assert not result.successful and 'read-only' in result.reason and 'autostart' in result.reason


def test_use_sim_time_cannot_change_at_run_time(make_harness):
    # The attack: a real-time controller told use_sim_time:=true while it runs froze its
    # ticks (no /clock) and reported OK. The change is refused with the reason, and the
    # ticks go on at the control rate on the wall clock.
    harness, feeder = running(make_harness)
    client = AsyncParameterClient(harness.driver, '/ntsm_controller')
    harness.spin_until(lambda: client.services_are_ready(), 'parameter services')
    future = client.set_parameters([Parameter('use_sim_time', value=True)])
    harness.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
    result = future.result().results[0]
    assert not result.successful
    assert 'use_sim_time' in result.reason and 'read-only' in result.reason
    controller = harness.controller
    assert controller.get_parameter('use_sim_time').value is False
    assert not controller.get_clock().ros_time_is_active
    count = len(harness.commands)
    harness.spin_until(lambda: len(harness.commands) > count + 50, 'commands after')
    assert controller.supervisor.state is SafetyState.ENABLED


def test_gain_change_takes_effect_at_the_next_tick(make_harness):
    harness = make_harness(law='p', autostart=True)
    t = T0
    u = harness.step(t, position=0.7, theta_d=0.75)
    assert u == 10.0 * (0.75 - 0.7)                      # eq. (50), Kp = 10
    assert harness.controller.set_parameters([Parameter('kp', value=20)])[0].successful
    t += PERIOD
    assert harness.step(t, position=0.7, theta_d=0.75) == 20.0 * (0.75 - 0.7)


def test_law_switch_is_refused_while_enabled_and_taken_while_disabled(make_harness):
    harness = make_harness(law='p', autostart=True)
    harness.step(T0)
    refused = harness.controller.set_parameters([Parameter('law', value='ntsm')])[0]
    assert not refused.successful and 'not enabled' in refused.reason
    assert harness.controller.get_parameter('law').value == 'p'
    assert harness.enable(False).success
    assert harness.controller.set_parameters([Parameter('law', value='ntsm')])[0].successful
    assert harness.step(T0 + PERIOD, position=0.7, theta_d=0.75) == 0.0   # disabled
    assert harness.enable(True).success
    u = harness.step(T0 + 2 * PERIOD, position=0.7, theta_d=0.75)
    expected = NtsmLaw(current_limit=8.0).update(0.7, 0.0, 0.75, 0.0, 0.0, 1e-3)
    assert u == expected.u
    assert field(harness.states[-1], 's') == expected.s


def test_controller_state_layout_is_labelled(make_harness):
    harness = make_harness(law='p', autostart=True)
    harness.step(T0)
    harness.spin_until(lambda: harness.states, 'controller_state')
    msg = harness.states[-1]
    assert [dim.label for dim in msg.layout.dim] == list(STATE_FIELDS)
    assert len(msg.data) == len(STATE_FIELDS)
    assert field(msg, 'e') == 0.75 - 0.7
    assert field(msg, 'u') == harness.commands[-1]
    assert field(msg, 'state') == 1.0
    assert field(msg, 'tick_time') == T0 / 1e9
    assert field(msg, 'state_age') == 0.0      # lock-step: the state of the tick's instant


def test_joint_selected_by_name(make_harness):
    harness = make_harness(law='p', autostart=True, joint_name='ankle')
    t = T0
    count = len(harness.commands)
    msg = JointState(name=['hip', 'knee', 'ankle'], position=[0.1, 0.7, 1.5],
                     velocity=[0.0, 0.0, 0.0], effort=[])
    msg.header.stamp = time_msg(t)
    harness.state_pub.publish(msg)
    harness.send_reference(t, 1.45, joint='ankle')
    harness.send_clock(t)
    harness.spin_until(lambda: len(harness.commands) > count, 'command')
    assert harness.commands[-1] == 10.0 * (1.45 - 1.5)


def test_starts_disabled_and_enable_service(make_harness):
    harness = make_harness(law='p')
    harness.send_state(T0)
    harness.send_reference(T0)
    assert harness.transition(Transition.TRANSITION_ACTIVATE)
    assert harness.step(T0 + PERIOD) == 10.0 * (0.75 - 0.7)
    assert harness.enable(False).success                    # the operator's button
    assert harness.step(T0 + 2 * PERIOD) == 0.0
    assert harness.controller.supervisor.state is SafetyState.DISABLED
    assert harness.lifecycle_state() == 'active'            # still commanding: 0 A
    response = harness.enable(True)
    assert response.success, response.message
    assert harness.step(T0 + 3 * PERIOD) == 10.0 * (0.75 - 0.7)


# -- lock-step pending-tick rule -------------------------------------------------------

def plant(theta: float, theta_dot: float, u: float) -> tuple[float, float]:
    """Step a toy plant for the determinism test: theta_ddot = 2 u - 3 theta_dot."""
    dt = 1e-3
    return theta + dt * theta_dot, theta_dot + dt * (2.0 * u - 3.0 * theta_dot)


def run_lockstep(harness: Harness, order: str, steps: int = 25) -> list[float]:
    theta, theta_dot = 0.6, 0.0
    out = []
    for k in range(steps):
        t = T0 + k * PERIOD
        theta_d = math.pi / 4 + math.pi / 6 * math.sin(k * 1e-3)
        count = len(harness.commands)
        for item in order:
            if item == 's':
                harness.send_state(t, theta, theta_dot)
            elif item == 'r':
                harness.send_reference(t, theta_d, math.pi / 6 * math.cos(k * 1e-3))
            else:
                harness.send_clock(t)
                if order.index('c') < 2:
                    # Inactive until autostart activates it: the tick is held instead.
                    harness.spin_until(lambda: t in (harness.controller.loop.ticks.pending_ns,
                                                     harness.controller._held_ns),
                                       'pending tick')
        harness.spin_until(lambda: len(harness.commands) > count, 'command')
        u = harness.commands[-1]
        out.append(u)
        theta, theta_dot = plant(theta, theta_dot, u)
    return out


@pytest.mark.slow
def test_lockstep_commands_identical_whatever_the_arrival_order(ros_env):
    # If /clock, joint_states and reference arrive in any order, then the commands of a
    # lock-step run are bit-identical (doc/lockstep.md, pending-tick rule); and so are
    # those of a controller that ticks on the joint_states stamps and takes no /clock.
    runs = {}
    pending = {}
    for order in ('src', 'csr', 'rcs', 'sr', 'rs'):
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=int(ros_env['ROS_DOMAIN_ID']))
        try:
            source = 'clock' if 'c' in order else 'joint_states'
            harness = Harness(ctx, law='ntsm', autostart=True, filter_cutoff_hz=100.0,
                              estimate_velocity=True, tick_source=source)
            runs[order] = run_lockstep(harness, order)
            pending[order] = harness.controller.loop.counters['pending_ticks']
            clock_readers = harness.clock_pub.get_subscription_count()
            harness.close()
        finally:
            rclpy.try_shutdown(context=ctx)
        assert clock_readers == (1 if source == 'clock' else 0), order
    # The first tick comes while the node is inactive (autostart activates it on the first
    # valid state and reference): it is held and runs at activation, the others pend.
    assert pending['src'] == 0 and pending['csr'] == 24 and pending['rcs'] == 24
    assert pending['sr'] == 24 and pending['rs'] == 0   # the state is the tick
    assert any(u != 0.0 for u in runs['src'])
    assert runs['src'] == runs['csr'] == runs['rcs'] == runs['sr'] == runs['rs']


# -- safety ----------------------------------------------------------------------------

def test_nan_state_gives_zero_current_and_fault(make_harness):
    harness = make_harness(law='p', autostart=True)
    assert harness.step(T0) != 0.0
    t = T0 + PERIOD
    count = len(harness.commands)
    harness.send_state(t, position=math.nan)
    harness.send_reference(t)
    harness.send_clock(t)
    harness.spin_until(lambda: len(harness.commands) > count, 'command')
    assert harness.commands[-1] == 0.0
    assert harness.controller.supervisor.state is SafetyState.FAULT
    assert harness.controller.supervisor.counts()['rejected']['non_finite'] == 1


def test_wrong_length_and_out_of_range_rejected(make_harness):
    harness = make_harness(law='p', autostart=True)
    harness.step(T0)
    t = T0 + PERIOD
    count = len(harness.commands)
    harness.send_state(t, names=('knee', 'hip'), positions=[0.7])   # 2 names, 1 position
    harness.send_reference(t)
    harness.send_clock(t)
    harness.spin_until(lambda: len(harness.commands) > count, 'command')
    assert harness.commands[-1] == 0.0
    assert harness.controller.supervisor.counts()['rejected']['length_mismatch'] == 1
    harness.send_state(t + PERIOD, position=3.0)                    # > 2 pi / 3 + margin
    assert harness.controller.supervisor.counts()['rejected']['out_of_range'] == 1


class Feeder:
    """Real time: publish a valid knee state (or none, or another joint) every 1 ms."""

    def __init__(self, harness: Harness) -> None:
        self.harness = harness
        self.mode = 'knee'
        self.references = True
        driver = harness.driver
        self.timer = driver.create_timer(1e-3, self.tick)

    def tick(self) -> None:
        if self.mode == 'off':
            return
        now = self.harness.driver.get_clock().now().nanoseconds
        names = ('knee',) if self.mode == 'knee' else ('hip',)
        self.harness.send_state(now, names=names, wait=False)
        if self.references:
            self.harness.send_reference(now, wait=False)


def running(make_harness: Callable[..., Harness]) -> tuple[Harness, Feeder]:
    """Return a real-time autostarted p-law harness, fed at 1 kHz, once it commands current."""
    harness = make_harness(law='p', sim_time=False, autostart=True, state_timeout=0.05)
    feeder = Feeder(harness)
    harness.spin_until(lambda: harness.commands and harness.commands[-1] != 0.0, 'output')
    return harness, feeder


def test_watchdog_latches_and_needs_re_enable(make_harness):
    harness, feeder = running(make_harness)
    supervisor = harness.controller.supervisor
    feeder.mode = 'off'
    harness.spin_until(lambda: supervisor.state is SafetyState.FAULT, 'watchdog')
    assert supervisor.counts()['faults']['stale_state'] == 1
    # A command published just before the fault may still be in flight; the publisher's
    # order holds, so everything from the first 0 A on must be 0 A.
    count = len(harness.commands)
    harness.spin_until(lambda: 0.0 in harness.commands[count:], 'first command after fault')
    count += harness.commands[count:].index(0.0)
    harness.spin_until(lambda: len(harness.commands) > count + 20, 'commands while faulted')
    assert set(harness.commands[count:]) == {0.0}           # 0 A at the control rate
    feeder.mode = 'knee'                                    # fresh data: still latched
    fresh = supervisor.stats.ticks
    harness.spin_until(lambda: supervisor.stats.ticks > fresh + 20, 'ticks with fresh data')
    assert supervisor.state is SafetyState.FAULT
    assert harness.commands[-1] == 0.0
    response = harness.enable(True)
    assert response.success, response.message
    harness.spin_until(lambda: harness.commands[-1] != 0.0, 'output after re-enable')


def test_a_restarted_trajectory_publisher_is_not_followed_without_enable(make_harness,
                                                                         rclpy_context):
    # trajectory_publisher stopped while enabled and started again, after a pause, at
    # another angle (0.38 -> 1.30 rad): the pause faults the output, and the new stream
    # is accepted but drives nothing until ~/enable.
    from orthosis_ntsm.nodes.trajectory import TrajectoryPublisher

    harness = make_harness(law='p', sim_time=False, autostart=True, state_timeout=0.05)
    feeder = Feeder(harness)
    feeder.references = False
    controller = harness.controller
    supervisor = controller.supervisor

    def trajectory(mean: float) -> TrajectoryPublisher:
        node = TrajectoryPublisher(context=rclpy_context, parameter_overrides=[
            Parameter('mean', value=mean), Parameter('amplitude', value=0.0),
            Parameter('rate_hz', value=100.0)])
        harness.executor.add_node(node)
        return node

    first = trajectory(0.38)
    harness.spin_until(lambda: harness.commands and harness.commands[-1] != 0.0, 'output')
    harness.executor.remove_node(first)
    first.destroy_node()

    def reference_age() -> float:
        age = supervisor._reference.age(controller.get_clock().now().nanoseconds / 1e9)
        return -1.0 if age is None else age
    harness.spin_until(lambda: reference_age() > 0.6, 'a pause of the reference')
    second = trajectory(1.30)
    seen = controller.loop.ticks.reference_seen_ns
    harness.spin_until(lambda: controller.loop.ticks.reference_seen_ns != seen, 'restarted source')
    count = len(harness.commands)
    harness.spin_until(lambda: reference_age() < 0.05 and len(harness.commands) > count + 200,
                       'commands with the restarted source')
    try:
        assert supervisor.state is SafetyState.FAULT
        assert supervisor.counts()['faults']['stale_reference'] == 1
        assert set(harness.commands[count:]) == {0.0}
        response = harness.enable(True)
        assert response.success, response.message
        harness.spin_until(lambda: harness.commands[-1] != 0.0, 'output after ~/enable')
    finally:
        harness.executor.remove_node(second)
        second.destroy_node()


def test_a_second_controller_on_the_command_topic_faults_and_says_error(make_harness):
    harness, feeder = running(make_harness)
    supervisor = harness.controller.supervisor
    backup = rclpy.create_node('backup_controller', context=harness.driver.context)
    backup.create_publisher(Float64, 'current_command', 10)
    harness.executor.add_node(backup)
    try:
        harness.spin_until(lambda: supervisor.state is SafetyState.FAULT, 'fault')
        assert supervisor.counts()['faults']['command_conflict'] == 1
        status = harness.controller.diagnostics_message().status[0]
        assert status.level == bytes([2]) and '2 publishers on current_command' in status.message
        refused = harness.enable(True)
        assert not refused.success and '2 publishers' in refused.message
    finally:
        harness.executor.remove_node(backup)
        backup.destroy_node()
    harness.spin_until(lambda: harness.controller._loop.publishers.count == 1, 'one left')
    assert harness.enable(True).success
    harness.spin_until(lambda: harness.commands[-1] != 0.0, 'output after ~/enable')


def test_a_slow_drain_of_the_inputs_is_not_a_clock_going_back(make_harness):
    # Under load the tick's drain of the delivered inputs takes long, and joint states
    # arrive meanwhile: judged against a clock read before the drain, they were newer
    # than the tick (clock_backwards). The tick reads its time after the drain.
    harness, feeder = running(make_harness)
    controller = harness.controller
    supervisor = controller.supervisor
    take_inputs = controller._take_inputs
    slow = []

    def slow_drain() -> None:
        if not slow:
            # A drain that takes 80 ms, in which joint states and setpoints keep coming
            # (the feeder shares this thread, so they are sent from here).
            slow.append(controller.loop.counters['ticks'])
            end = time.monotonic() + 0.08
            while time.monotonic() < end:
                now = harness.driver.get_clock().now().nanoseconds
                harness.send_state(now, wait=False)
                harness.send_reference(now, wait=False)
                take_inputs()
                time.sleep(0.001)     # the pace of the sources, not a wait on data
        take_inputs()
    controller._take_inputs = slow_drain
    harness.spin_until(lambda: slow and controller.loop.counters['ticks'] > slow[0] + 20,
                       'ticks after the slow drain')
    assert supervisor.counts()['faults']['clock_backwards'] == 0
    assert supervisor.state is SafetyState.ENABLED


def test_missing_joint_gives_zero_current_and_is_counted(make_harness):
    harness, feeder = running(make_harness)
    supervisor = harness.controller.supervisor
    feeder.mode = 'hip'
    harness.spin_until(lambda: supervisor.counts()['rejected']['missing_joint'] > 0,
                       'rejection')
    harness.spin_until(lambda: supervisor.state is SafetyState.FAULT, 'fault')
    assert supervisor.counts()['faults']['stale_state'] == 1
    harness.spin_until(lambda: harness.commands[-1] == 0.0, 'zero current')


def test_estop_latched_until_released_and_enabled(make_harness):
    harness, feeder = running(make_harness)
    supervisor = harness.controller.supervisor
    harness.estop_pub.publish(Bool(data=True))
    harness.spin_until(lambda: supervisor.state is SafetyState.ESTOP, 'e-stop')
    harness.spin_until(lambda: harness.commands[-1] == 0.0, 'zero current')
    refused = harness.enable(True)
    assert not refused.success and 'e-stop' in refused.message
    harness.estop_pub.publish(Bool(data=False))
    harness.spin_until(lambda: 'released' in harness.controller.diagnostics_message()
                       .status[0].message, 'release')
    assert supervisor.state is SafetyState.ESTOP and harness.commands[-1] == 0.0
    assert harness.enable(True).success
    harness.spin_until(lambda: harness.commands[-1] != 0.0, 'output after enable')


class SentMessages(list):
    """Stands in for a publisher: keeps what would be published."""

    def publish(self, msg) -> None:
        self.append(msg)


class Lines(list):
    """Stands in for a logger: keeps ``(level, line)`` of every line logged."""

    def error(self, line: str, **_kwargs) -> None:
        self.append(('error', line))

    def warning(self, line: str, **_kwargs) -> None:
        self.append(('warning', line))

    def info(self, line: str, **_kwargs) -> None:
        self.append(('info', line))


def test_an_estop_burst_is_zero_at_once_and_says_it_at_a_bounded_rate(make_harness):
    # 1000 back-to-back e-stop toggles: each is a safety event, but the node logs at most
    # LOG_BURST lines a second and sends a status at most every DIAGNOSTICS_INTERVAL on
    # events, so its callbacks stay short; from the first press on, every command is 0 A.
    from orthosis_ntsm.core.throttle import DIAGNOSTICS_INTERVAL
    from orthosis_ntsm.core.throttle import LOG_BURST
    from orthosis_ntsm.core.throttle import LOG_WINDOW

    harness, feeder = running(make_harness)
    controller = harness.controller
    supervisor = controller.supervisor
    lines = Lines()
    controller.get_logger = lambda: lines
    sent = controller._diagnostics_pub = SentMessages()
    estop_pub = harness.driver.create_publisher(Bool, 'estop', 1000)
    harness.spin_until(lambda: estop_pub.get_subscription_count() > 0, 'e-stop reader')
    start, before = time.monotonic(), len(harness.commands)
    for k in range(1000):
        estop_pub.publish(Bool(data=k % 2 == 0))
    harness.spin_until(lambda: supervisor.state is SafetyState.ESTOP, 'e-stop')
    ticks = controller.loop.counters['ticks']
    harness.spin_until(lambda: controller.loop.counters['ticks'] > ticks + 200, 'ticks after')
    elapsed = time.monotonic() - start
    presses = supervisor.counts()['faults']['estop']
    assert presses > 10                                   # the burst came through
    assert len(lines) <= LOG_BURST * (elapsed / LOG_WINDOW + 1)
    assert any('safety events not logged' in line for _, line in lines) or len(lines) < 10
    assert len(sent) <= elapsed / DIAGNOSTICS_INTERVAL + elapsed * 5.0 + 2
    count = len(harness.commands)
    harness.spin_until(lambda: len(harness.commands) > count + 50, 'commands')
    first_zero = harness.commands.index(0.0, before)
    assert set(harness.commands[first_zero:]) == {0.0}


def test_real_time_diagnostics_go_out_after_the_next_tick_command(make_harness):
    harness, feeder = running(make_harness)
    controller = harness.controller
    sent = controller._diagnostics_pub = SentMessages()
    controller._on_diagnostics()
    assert sent == []                    # due: not built in the timer's own phase
    ticks = controller.loop.counters['ticks']
    harness.spin_until(lambda: sent, 'diagnostics after a tick')
    assert controller.loop.counters['ticks'] == ticks + 1       # sent by the first tick after
    controller._on_diagnostics()
    controller._on_diagnostics()
    assert len(sent) == 2                # due twice without a tick: sent by the timer


def test_lockstep_diagnostics_go_out_from_their_timer(make_harness):
    harness = make_harness(law='p')
    sent = harness.controller._diagnostics_pub = SentMessages()
    harness.controller._on_diagnostics()
    assert len(sent) == 1                # sim time may stop; the steady timer must send


def test_diagnostics_content(make_harness):
    harness, feeder = running(make_harness)
    feeder.mode = 'off'
    harness.spin_until(lambda: harness.controller.supervisor.state is SafetyState.FAULT,
                       'fault')
    count = len(harness.diagnostics)
    harness.spin_until(lambda: len(harness.diagnostics) > count, '/diagnostics')
    status = harness.diagnostics[-1].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert status.name == '/ntsm_controller: safety'
    assert status.level == bytes([2])                      # ERROR in FAULT
    assert status.hardware_id == 'knee'
    assert values['state'] == 'FAULT'
    assert values['last_fault_reason'] == 'stale_state'
    assert values['faults.stale_state'] == '1'
    assert int(values['ticks']) >= 1                       # how many in 50 ms: load
    for key in ('period_p50_ms', 'period_p99_ms', 'period_max_ms', 'late_ticks',
                'rejected.missing_joint', 'pending_ticks', 'law'):
        assert key in values
    # The periods are measured (how close to 1 ms they come under load is bench_cpu's and
    # bench_realtime's to say): at least one period, none shorter than a grid step allows.
    assert float(values['period_max_ms']) >= float(values['period_p50_ms']) > 0.5


def test_enabled_without_commands_says_error(make_harness):
    # Ticks frozen while joint states keep coming (here: sim time with no /clock), so
    # the stall watchdog sees live data: the output is ENABLED but silent. /diagnostics
    # must say ERROR, naming the reason, whatever froze the ticks.
    harness = make_harness(law='p', autostart=True)
    Feeder(harness)
    controller = harness.controller
    harness.spin_until(lambda: controller.supervisor.state is SafetyState.ENABLED, 'enabled')

    def silent_error() -> bool:
        return any(status.level == bytes([2]) and 'no command' in status.message
                   for msg in harness.diagnostics for status in msg.status)
    harness.spin_until(silent_error, 'ERROR for a silent enabled output')
    assert controller.supervisor.state is SafetyState.ENABLED
    assert harness.commands == []


def test_real_time_autostart_waits_for_a_steady_stream(make_harness):
    # A new graph's start-up gaps: states, a 120 ms gap (over state_timeout 50 ms), states
    # again. Autostart enables only autostart_settle (0.3 s) after the gap, never on the
    # first state; until then the diagnostics say what it waits for.
    harness = make_harness(law='p', sim_time=False, autostart=True, state_timeout=0.05,
                           autostart_settle=0.3)
    feeder = Feeder(harness)
    supervisor = harness.controller.supervisor
    harness.spin_until(lambda: 'autostart waits' in
                       harness.controller.diagnostics_message().status[0].message,
                       'diagnostics saying what autostart waits for')
    assert supervisor.state is SafetyState.DISABLED
    feeder.mode = 'off'
    stopped = time.monotonic()
    harness.spin_until(lambda: time.monotonic() - stopped > 0.12, 'a 120 ms gap')
    feeder.mode = 'knee'
    resumed = time.monotonic()
    harness.spin_until(lambda: supervisor.state is SafetyState.ENABLED, 'autostart', 10.0)
    assert time.monotonic() - resumed >= 0.3
    harness.spin_until(lambda: harness.commands and harness.commands[-1] != 0.0, 'output')


# -- ros2control input ---------------------------------------------------------------------

BROADCASTER_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
"""joint_state_broadcaster's rclcpp::SystemDefaultsQoS as rmw resolves it: reliable, 10."""


def test_a_joint_state_broadcaster_message_drives_the_knee_and_a_nan_position_faults(
        make_harness):
    # Six joints in the broadcaster's order, NaN where a joint lacks an interface (effort
    # everywhere, velocity on the knee too): the controller estimates velocity, so only
    # the knee's position is read. A NaN position while enabled latches FAULT at 0 A.
    harness = make_harness(law='p', autostart=True, joint_name='right_knee')
    publisher = harness.driver.create_publisher(JointState, 'joint_states', BROADCASTER_QOS)
    harness.spin_until(lambda: publisher.get_subscription_count() > 0, 'broadcaster matched')
    nan = math.nan
    controller = harness.controller

    def step(t_ns: int, knee: float) -> float:
        msg = JointState(name=['left_ankle', 'left_hip', 'left_knee',
                               'right_ankle', 'right_hip', 'right_knee'],
                         position=[0.1, 0.2, 0.3, 0.4, 0.5, knee],
                         velocity=[nan] * 6, effort=[nan] * 6)
        msg.header.stamp = time_msg(t_ns)
        count = len(harness.commands)
        publisher.publish(msg)
        harness.spin_until(lambda: controller.loop.ticks.state_seen_ns == t_ns
                           or controller.supervisor.counts()['rejected']['non_finite'],
                           'joint state judged')
        harness.send_reference(t_ns, 0.75, joint='right_knee')
        harness.send_clock(t_ns)
        harness.spin_until(lambda: len(harness.commands) > count, f'command of tick {t_ns}')
        return harness.commands[-1]

    assert step(T0, 0.7) == pytest.approx(10.0 * (0.75 - 0.7))     # eq. (50), Kp = 10
    assert controller.supervisor.state is SafetyState.ENABLED
    assert step(T0 + PERIOD, nan) == 0.0
    assert controller.supervisor.state is SafetyState.FAULT
    assert step(T0 + 2 * PERIOD, 0.7) == 0.0                      # latched
    assert controller.supervisor.counts()['faults']['non_finite'] == 1


def test_no_client_can_raise_a_safety_limit_at_run_time(make_harness):
    # Anyone on the domain can call set_parameters: the limits are start-only (set by a
    # params file or -p), so ROS refuses the change with the reason and the value stays.
    harness = make_harness()
    client = AsyncParameterClient(harness.driver, '/ntsm_controller')
    harness.spin_until(lambda: client.services_are_ready(), 'parameter services')
    controller = harness.controller
    for name, value in (('current_limit', 100.0), ('state_timeout', 1.0),
                        ('max_reference_velocity', 4.0), ('max_velocity', 50.0),
                        ('soft_limit_margin', 0.0), ('position_margin', 0.5),
                        ('stall_timeout', 10.0)):
        before = controller.get_parameter(name).value
        assert controller.describe_parameter(name).read_only, name
        future = client.set_parameters([Parameter(name, value=value)])
        harness.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
        result = future.result().results[0]
        assert not result.successful and 'read-only' in result.reason, (name, result.reason)
        assert controller.get_parameter(name).value == before
    assert controller.supervisor.current_limit == 8.0
    assert controller.supervisor.params['state_timeout'] == 0.01


# -- lifecycle (through ~/change_state and ~/get_state) ----------------------------------

def test_configure_creates_the_interfaces_and_cleanup_removes_them(make_harness):
    harness = make_harness(law='p', configure=False)
    driver = harness.driver
    assert harness.lifecycle_state() == 'unconfigured'
    assert driver.count_publishers('/current_command') == 0
    assert harness.transition(Transition.TRANSITION_CONFIGURE)
    assert harness.lifecycle_state() == 'inactive'
    harness.spin_until(lambda: driver.count_publishers('/current_command') == 1
                       and harness.enable_client.service_is_ready(), 'interfaces')
    refused = harness.enable(True)                     # inactive: asks for the activate
    assert not refused.success and 'no valid joint state' in refused.message
    assert harness.lifecycle_state() == 'inactive'
    assert harness.transition(Transition.TRANSITION_CLEANUP)
    assert harness.lifecycle_state() == 'unconfigured'
    harness.spin_until(lambda: driver.count_publishers('/current_command') == 0
                       and driver.count_subscribers('/joint_states') == 0, 'interfaces gone')
    assert harness.transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
    assert harness.lifecycle_state() == 'finalized'


def test_activate_refused_without_a_valid_joint_state_and_held_tick_runs_at_activate(
        make_harness):
    harness = make_harness(law='p')
    assert not harness.transition(Transition.TRANSITION_ACTIVATE)
    assert harness.lifecycle_state() == 'inactive'
    assert harness.controller.supervisor.state is SafetyState.DISABLED
    harness.send_reference(T0)
    harness.send_clock(T0)                       # inactive: the tick waits, no command
    harness.spin_until(lambda: harness.controller._held_ns == T0, 'held tick')
    assert not harness.transition(Transition.TRANSITION_ACTIVATE)   # still no joint state
    assert harness.commands == []
    harness.send_state(T0)
    assert harness.transition(Transition.TRANSITION_ACTIVATE)
    assert harness.lifecycle_state() == 'active'
    harness.spin_until(lambda: harness.commands, 'the held tick')
    assert harness.commands == [10.0 * (0.75 - 0.7)]      # one command for the tick at T0


def test_deactivate_gives_zero_on_the_next_tick_then_no_command(make_harness):
    harness = make_harness(law='p')
    harness.send_state(T0)
    harness.send_reference(T0)
    assert harness.transition(Transition.TRANSITION_ACTIVATE)
    assert harness.step(T0 + PERIOD) == 10.0 * (0.75 - 0.7)
    assert harness.transition(Transition.TRANSITION_DEACTIVATE)
    assert harness.lifecycle_state() == 'inactive'
    assert harness.step(T0 + 2 * PERIOD) == 0.0            # the next tick: 0 A
    count = len(harness.commands)
    harness.send_state(T0 + 3 * PERIOD)
    harness.send_reference(T0 + 3 * PERIOD)
    harness.send_clock(T0 + 3 * PERIOD)
    harness.spin_until(lambda: harness.controller._held_ns == T0 + 3 * PERIOD, 'held tick')
    assert len(harness.commands) == count                  # inactive: nothing goes out
    assert harness.transition(Transition.TRANSITION_ACTIVATE)
    harness.spin_until(lambda: len(harness.commands) > count, 'command at activation')
    assert harness.commands[count:] == [10.0 * (0.75 - 0.7)]


def test_no_transition_clears_a_fault_only_enable_with_fresh_data_does(make_harness):
    harness = make_harness(law='p', sim_time=False, state_timeout=0.05)
    feeder = Feeder(harness)
    controller = harness.controller

    def ready() -> bool:
        return controller.supervisor.diagnostics(
            controller.get_clock().now().nanoseconds / 1e9).values[2][1] == 'True'
    harness.spin_until(ready, 'ready')
    assert harness.transition(Transition.TRANSITION_ACTIVATE)
    harness.spin_until(lambda: harness.commands and harness.commands[-1] != 0.0, 'output')
    feeder.mode = 'off'
    harness.spin_until(lambda: controller.supervisor.state is SafetyState.FAULT, 'stale fault')
    assert harness.lifecycle_state() == 'active'           # active, 0 A, FAULT on diagnostics
    assert harness.transition(Transition.TRANSITION_DEACTIVATE)
    assert controller.supervisor.state is SafetyState.FAULT
    # A cleanup and a configure build a new loop: it takes the latch over.
    assert harness.transition(Transition.TRANSITION_CLEANUP)
    assert harness.transition(Transition.TRANSITION_CONFIGURE)
    assert controller.supervisor.state is SafetyState.FAULT
    feeder.mode = 'knee'                                   # fresh data: still no transition
    harness.spin_until(ready, 'ready')
    assert harness.transition(Transition.TRANSITION_ACTIVATE)
    assert harness.lifecycle_state() == 'active'
    assert controller.supervisor.state is SafetyState.FAULT
    count = len(harness.diagnostics)
    harness.spin_until(lambda: len(harness.diagnostics) > count, '/diagnostics')
    status = harness.diagnostics[-1].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == bytes([2]) and status.message.startswith('FAULT (stale_state)')
    assert values['state'] == 'FAULT' and values['lifecycle'] == 'active'
    count = len(harness.commands)
    harness.spin_until(lambda: len(harness.commands) > count + 5, 'commands while latched')
    assert set(harness.commands[count + 1:]) == {0.0}
    answer = harness.enable(True)                          # the operator's explicit act
    assert answer.success and 'was FAULT' in answer.message
    assert controller.supervisor.state is SafetyState.ENABLED
    count = len(harness.commands)
    harness.spin_until(lambda: len(harness.commands) > count + 5
                       and harness.commands[-1] != 0.0, 'output after ~/enable')


def test_an_error_in_a_transition_leaves_the_output_at_zero_and_unconfigured(make_harness):
    harness = make_harness(law='p')
    harness.send_state(T0)
    harness.send_reference(T0)
    assert harness.transition(Transition.TRANSITION_ACTIVATE)
    assert harness.step(T0 + PERIOD) != 0.0
    count = len(harness.commands)

    def broken(_state):
        raise RuntimeError('a bug in a transition')
    harness.controller._callbacks[State.TRANSITION_STATE_DEACTIVATING] = broken
    assert not harness.transition(Transition.TRANSITION_DEACTIVATE)
    assert harness.lifecycle_state() == 'unconfigured'           # through ErrorProcessing
    harness.spin_until(lambda: len(harness.commands) > count, '0 A')
    assert harness.commands[count:] == [0.0]
    assert harness.controller.loop is None and harness.controller._ticker is None
