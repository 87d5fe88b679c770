# Copyright 2026 The adaptive_regulator developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""The controller node in-process: message mapping, the law, parameter updates, start-up checks."""

import subprocess
import sys
import threading
import time

from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.core.regulator import adapt, control
from adaptive_regulator.nodes import topics
from adaptive_regulator.nodes.regulator_node import RegulatorNode, SkippedStates
from adaptive_regulator.tools.lib.scenario import load_scenario
from conftest import wait_for
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Point, PointStamped, PoseStamped
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

PARAMS = 'config/paper_two_link.yaml'


@pytest.fixture
def ros(ros_env):
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture
def rig(ros):
    """Yield a controller node and a probe node that feeds it and listens, on one executor."""
    ctrl = RegulatorNode(cli_args=['--ros-args', '--params-file', PARAMS])
    probe = rclpy.create_node('probe')
    received = {'cmd': [], 'label': [], 'state': [], 'monitor': {}}

    def on_command(msg):
        received['cmd'].append(np.array(msg.data))
        received['label'].append(msg.layout.dim[0].label)

    probe.create_subscription(Float64MultiArray, '/effort_controller/commands', on_command, 10)
    probe.create_subscription(Float64MultiArray, '/regulator/state',
                              lambda m: received['state'].append(m), 10)
    for topic in (topics.COMMANDS, topics.STATE):
        probe.create_subscription(Float64MultiArray, topics.monitor_topic(topic),
                                  received['monitor'].setdefault(topic, []).append,
                                  topics.MONITOR_QOS)
    pubs = {'js': probe.create_publisher(JointState, '/joint_states', 10),
            'pose': probe.create_publisher(PoseStamped, '/end_effector/pose', 10)}
    executor = SingleThreadedExecutor()
    executor.add_node(ctrl)
    executor.add_node(probe)

    def spin_until(pred, timeout=10.0):
        return wait_for(lambda: executor.spin_once(timeout_sec=0.01) or pred(), timeout)

    spin_until(lambda: pubs['js'].get_subscription_count()
               and pubs['pose'].get_subscription_count()
               and probe.count_publishers('/effort_controller/commands'))
    yield ctrl, pubs, received, spin_until
    executor.shutdown()
    ctrl.destroy_node()
    probe.destroy_node()


def joint_state(names, q, qdot, t):
    msg = JointState(name=names, position=list(q), velocity=list(qdot))
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int(round((t % 1) * 1e9))
    return msg


def pose(x, t=0.0, frame='world'):
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int(round((t % 1) * 1e9))
    msg.pose.position.x, msg.pose.position.y = float(x[0]), float(x[1])
    return msg


def test_command_is_the_core_law_in_the_configured_joint_order(rig):
    ctrl, pubs, received, spin_until = rig
    setup = load_scenario(PARAMS)
    config, est = setup.config, setup.estimates
    q, qdot, x = np.array([0.5, -0.5]), np.array([0.3, -0.2]), np.array([2.39, 0.86])
    pubs['pose'].publish(pose(x, 3.0))
    spin_until(lambda: ctrl._x is not None)
    # Reversed order plus a joint the controller does not know.
    pubs['js'].publish(joint_state(['gripper', 'joint2', 'joint1'], [9.0, q[1], q[0]],
                                   [9.0, qdot[1], qdot[0]], 3.0))
    spin_until(lambda: received['cmd'])
    expected, e = control(config, est, q, qdot, x)
    np.testing.assert_allclose(received['cmd'][0], expected, rtol=1e-12)
    spin_until(lambda: received['state'])
    state = received['state'][0]
    labels = state.layout.dim[0].label.split(',')
    record = dict(zip(labels, state.data))
    assert record['t'] == 3.0 and record['e_0'] == pytest.approx(e[0])
    # Two-link arm, joint 1 (docs/design.md): Y row [sgn qdot_1, 0] and Y_J row [., .] of unit
    # bound, so bound_1 = max|Fs_1| + ||kp|| (max|L1| + max|L2|) + kv_1.
    expected = (config.phi_box.abs_max[0] + np.linalg.norm(config.kp)
                * config.phi_j_box.abs_max.sum() + config.kv[0])
    assert record['tau_bound_0'] == pytest.approx(expected, rel=1e-12)


def test_adaptation_integrates_over_the_stamp_difference(rig):
    ctrl, pubs, received, spin_until = rig
    setup = load_scenario(PARAMS)
    config, est = setup.config, setup.estimates
    x = np.array([2.39, 0.86])
    pubs['pose'].publish(pose(x, 1.0))
    spin_until(lambda: ctrl._x is not None)
    q, qdot = np.array([0.5, -0.5]), np.array([0.3, -0.2])
    for t in (1.0, 1.05):
        pubs['js'].publish(joint_state(['joint1', 'joint2'], q, qdot, t))
        count = len(received['cmd'])
        spin_until(lambda: len(received['cmd']) > count)
    after = adapt(config, est, q, qdot, x, 0.05)
    np.testing.assert_allclose(ctrl._reg.estimates.phi_j_hat, after.phi_j_hat, rtol=1e-12)
    assert not np.allclose(after.phi_j_hat, est.phi_j_hat)


STAMPS = [1.0 + 0.005 * i for i in range(5)]       # 200 Hz of joint states


def feed_stamps(rig, state_rate):
    """Set ``state_rate``, then send a pose and a joint state at each of STAMPS, answered."""
    ctrl, pubs, received, spin_until = rig
    assert ctrl.set_parameters([Parameter('state_rate', value=state_rate)])[0].successful
    pubs['pose'].publish(pose([2.39, 0.86], 1.0))
    spin_until(lambda: ctrl._x is not None)
    for t in STAMPS:
        pubs['js'].publish(joint_state(['joint1', 'joint2'], [0.5, -0.5], [0.3, -0.2], t))
        count = len(received['cmd'])
        spin_until(lambda: len(received['cmd']) > count)


@pytest.mark.parametrize('rate, records', [(100.0, [1.0, 1.01, 1.02]), (0.0, STAMPS)])
def test_state_rate_thins_the_state_records_not_the_commands(rig, rate, records):
    """state_rate 100 Hz: one record per 10 ms of stamps; 0: one per update."""
    _, _, received, spin_until = rig
    feed_stamps(rig, rate)
    spin_until(lambda: len(received['state']) >= len(records), timeout=1.0)
    assert [m.data[0] for m in received['state']] == pytest.approx(records)
    assert len(received['cmd']) == len(STAMPS)
    assert received['label'][-1] == topics.ANSWERS + str(round(STAMPS[-1] * 1e9))


def test_the_monitor_copies_are_the_first_command_and_record_of_each_10_ms(rig):
    """monitor_rate 100 Hz: the commands and records of stamps 1.00, 1.01, 1.02 as sent."""
    _, _, received, spin_until = rig
    feed_stamps(rig, 0.0)
    copies = received['monitor']
    spin_until(lambda: len(copies[topics.STATE]) == len(copies[topics.COMMANDS]) == 3,
               timeout=1.0)
    assert [m.data[0] for m in copies[topics.STATE]] == pytest.approx([1.0, 1.01, 1.02])
    assert copies[topics.STATE] == received['state'][::2]
    assert [m.layout.dim[0].label for m in copies[topics.COMMANDS]] == received['label'][::2]
    assert [list(m.data) for m in copies[topics.COMMANDS]] == \
        [list(c) for c in received['cmd'][::2]]


class Publishers:
    """A stand-in node for topics.Monitor: it keeps the topics it was asked to publish on."""

    def __init__(self):
        self.topics = []

    def create_publisher(self, msg_type, topic, qos):
        self.topics.append(topic)
        return topic


def test_a_monitor_takes_the_first_stamp_of_each_period_and_one_that_went_back():
    node = Publishers()
    monitor = topics.Monitor(node, Float64MultiArray, topics.COMMANDS, 100.0)
    ms = 10**6
    assert [monitor.due(t * ms) for t in (0, 5, 9, 10, 19, 25, 21, 3, 4)] == \
        [True, False, False, True, False, True, False, True, False]
    off = topics.Monitor(node, Float64MultiArray, topics.STATE, 0.0)
    assert not any(off.due(t * ms) for t in (0, 10, 20))
    assert node.topics == ['/monitor/effort_controller/commands']


def test_parameter_updates_are_validated_and_recompute_the_bound(rig):
    ctrl = rig[0]
    result = ctrl.set_parameters([Parameter('kv', value=[1.0, -1.0])])[0]
    assert not result.successful and result.reason.startswith('kv:')
    result = ctrl.set_parameters([Parameter('phi_j_lower', value=[2.5, 0.05])])[0]
    assert not result.successful and 'phi_j_lower' in result.reason
    result = ctrl.set_parameters([Parameter('kp', value=[1000.0, 1000.0])])[0]
    assert not result.successful and 'effort_limits' in result.reason
    result = ctrl.set_parameters([Parameter('kp', value=[60.0, 40.0])])[0]
    assert result.successful
    assert ctrl._reg.config.kp.tolist() == [60.0, 40.0]
    assert ctrl._bound[0] == pytest.approx(1.0 + np.hypot(60, 40) * 3.0 + 1.0)
    result = ctrl.set_parameters([Parameter('joints', value=['a', 'b'])])[0]
    assert not result.successful   # read-only


def test_a_rejected_update_leaves_the_node_exactly_as_it_was(rig):
    ctrl = rig[0]
    before = (ctrl._reg.config, ctrl._bound.copy(), dict(ctrl._values),
              list(ctrl.get_parameter('kp').value))
    # kp valid alone, but together with kv it exceeds the limits: the whole update is refused.
    result = ctrl.set_parameters_atomically([Parameter('kp', value=[60.0, 40.0]),
                                             Parameter('kv', value=[900.0, 1.0])])
    assert not result.successful and result.reason.startswith('effort_limits:')
    assert ctrl._reg.config is before[0]
    np.testing.assert_array_equal(ctrl._bound, before[1])
    assert ctrl._values == before[2]
    assert list(ctrl.get_parameter('kp').value) == before[3]


def test_a_box_update_must_hold_the_current_estimates(rig):
    ctrl = rig[0]
    ctrl._reg.estimates.phi_j_hat[:] = [1.9, 0.9]       # where adaptation might have taken it
    result = ctrl.set_parameters([Parameter('phi_j_upper', value=[1.8, 1.0])])[0]
    assert not result.successful
    assert result.reason.startswith("phi_j_upper: the controller's current phi_j_hat [1.9, 0.9]")
    assert ctrl.set_parameters([Parameter('phi_j_upper', value=[1.95, 1.0])])[0].successful
    assert ctrl._reg.config.phi_j_box.upper.tolist() == [1.95, 1.0]


def test_refuses_to_start_when_the_bound_exceeds_the_limits(ros):
    over = [Parameter('effort_limits', value=[100.0, 100.0])]
    with pytest.raises(ConfigError, match='^effort_limits: .*joint 1: bound 434.7 N m'):
        RegulatorNode(cli_args=['--ros-args', '--params-file', PARAMS],
                      parameter_overrides=over)
    node = RegulatorNode(cli_args=['--ros-args', '--params-file', PARAMS],
                         parameter_overrides=over + [Parameter('allow_exceeding_limits',
                                                               value=True)])
    node.destroy_node()
    with pytest.raises(ConfigError, match='^kp:'):
        RegulatorNode(parameter_overrides=[Parameter('kp', value=[1.0, 2.0, 3.0])])


@pytest.mark.parametrize('override, message', [
    ('kpp:=[1.0, 2.0]', "kpp: not a parameter of 'regulator'; did you mean 'kp'?"),
])
def test_an_undeclared_name_exits_2_with_the_closest_declared_one(ros_env, override, message):
    proc = subprocess.run([sys.executable, '-m', 'adaptive_regulator.nodes.regulator_node',
                           '--ros-args', '--params-file', PARAMS, '-p', override],
                          capture_output=True, text=True, timeout=60, env=ros_env)
    assert proc.returncode == 2
    assert message in proc.stderr + proc.stdout


def test_bad_configuration_exits_nonzero_with_the_parameter_named(ros_env):
    proc = subprocess.run([sys.executable, '-m', 'adaptive_regulator.nodes.regulator_node',
                           '--ros-args', '--params-file', PARAMS, '-p', 'kv:=[1.0, -2.0]'],
                          capture_output=True, text=True, timeout=60, env=ros_env)
    assert proc.returncode == 2
    assert 'kv:' in proc.stderr + proc.stdout


def test_setpoint_topic_moves_x_d_and_rejects_bad_points(rig):
    ctrl, _, _, spin_until = rig
    probe = rclpy.create_node('setpoint_probe')
    pub = probe.create_publisher(PointStamped, '/regulator/setpoint', 10)
    spin_until(lambda: pub.get_subscription_count())
    pub.publish(PointStamped(point=Point(x=2.0, y=0.5)))
    spin_until(lambda: ctrl._reg.config.setpoint.tolist() == [2.0, 0.5])
    assert list(ctrl.get_parameter('setpoint').value) == [2.0, 0.5]
    for bad in ((float('nan'), 0.0), (3.5, 0.0)):        # NaN; outside the reach 3.0 m
        ctrl._on_setpoint(PointStamped(point=Point(x=bad[0], y=bad[1])))
        assert ctrl._reg.config.setpoint.tolist() == [2.0, 0.5]
    other = PointStamped(point=Point(x=1.0, y=0.5))
    other.header.frame_id = 'camera'
    ctrl._on_setpoint(other)
    assert ctrl._reg.config.setpoint.tolist() == [2.0, 0.5]
    # A later parameter update keeps the setpoint the topic set.
    assert ctrl.set_parameters([Parameter('kv', value=[2.0, 2.0])])[0].successful
    assert ctrl._reg.config.setpoint.tolist() == [2.0, 0.5]
    probe.destroy_node()


def test_bad_inputs_give_zero_effort_and_freeze_the_estimates(rig):
    ctrl, pubs, received, spin_until = rig
    q, qdot, x = np.array([0.5, -0.5]), np.array([0.3, -0.2]), np.array([2.39, 0.86])
    names = ['joint1', 'joint2']

    def answer(msg):
        count = len(received['cmd'])
        pubs['js'].publish(msg)
        spin_until(lambda: len(received['cmd']) > count)
        return received['cmd'][-1]

    pubs['pose'].publish(pose(x, 1.0))
    spin_until(lambda: ctrl._x is not None)
    assert np.any(answer(joint_state(names, q, qdot, 1.0)) != 0)
    frozen = ctrl._reg.estimates.copy()
    bad = [joint_state(names, [np.nan, 0.0], qdot, 1.001),          # NaN
           joint_state(['joint1'], q[:1], qdot[:1], 1.002),          # a joint missing
           joint_state(['joint1', 'joint1'], q, qdot, 1.003),        # duplicate names
           joint_state(names, q, qdot[:1], 1.004),                   # wrong length
           joint_state(names, q, qdot, 0.5),                         # stamp went back
           joint_state(names, q, qdot, 3.0),                         # jumped 2.5 s ahead
           joint_state(names, q, qdot, 3.05)]                        # pose 2.05 s old
    reasons = []
    for msg in bad:
        np.testing.assert_array_equal(answer(msg), 0.0)
        reasons.append(ctrl._guard.reason)
    np.testing.assert_array_equal(ctrl._reg.estimates.phi_j_hat, frozen.phi_j_hat)
    for reason, words in zip(reasons, ('NaN', 'map', 'map', 'map', 'went back',
                                       'jumped forward', 'pose is')):
        assert words in reason
    pubs['pose'].publish(pose([np.nan, 0.0], 3.0))                   # NaN pose: ignored
    pubs['pose'].publish(pose([1.0, 1.0], 3.0, frame='camera'))     # wrong frame: ignored
    pubs['pose'].publish(pose(x, 3.0))
    spin_until(lambda: ctrl._x_stamp == 3.0)
    np.testing.assert_array_equal(ctrl._x, x)


def test_messages_that_do_not_decode_are_dropped_with_a_warning(rig, capfd):
    ctrl, pubs, received, spin_until = rig
    garbage = b'\x00\x01\x00\x00' + b'\xff' * 12     # CDR header, then no valid string
    pubs['pose'].publish(garbage)                       # publish() sends bytes as they are
    pubs['js'].publish(garbage)
    said = []
    spin_until(lambda: said.append(capfd.readouterr().err) or 'does not decode' in ''.join(said))
    assert ctrl._x is None and not received['cmd']
    q, qdot, x = np.array([0.5, -0.5]), np.array([0.3, -0.2]), np.array([2.39, 0.86])
    pubs['pose'].publish(pose(x, 1.0))
    spin_until(lambda: ctrl._x is not None)
    pubs['js'].publish(joint_state(['joint1', 'joint2'], q, qdot, 1.0))
    spin_until(lambda: received['cmd'])
    setup = load_scenario(PARAMS)
    config, est = setup.config, setup.estimates
    np.testing.assert_allclose(received['cmd'][0], control(config, est, q, qdot, x)[0],
                               rtol=1e-12)


def test_joint_states_that_stop_make_the_controller_safe(rig):
    ctrl, pubs, received, spin_until = rig
    diagnostics = []
    ctrl.create_subscription(DiagnosticArray, '/diagnostics',
                             lambda m: diagnostics.append(m.status[0]), 10)
    pubs['pose'].publish(pose(np.array([2.39, 0.86]), 1.0))
    spin_until(lambda: ctrl._x is not None)
    pubs['js'].publish(joint_state(['joint1', 'joint2'], [0.5, -0.5], [0.0, 0.0], 1.0))
    spin_until(lambda: len(received['cmd']) == 1)
    # The plant's time runs (a second stamp); then it stops (a lockstep start is no loss).
    pubs['js'].publish(joint_state(['joint1', 'joint2'], [0.5, -0.5], [0.0, 0.0], 1.0005))
    spin_until(lambda: len(received['cmd']) == 2)
    start = time.monotonic()
    spin_until(lambda: any('no joint state' in d.message for d in diagnostics))
    waited = time.monotonic() - start          # joint_state_timeout is 0.1 s
    assert 0.08 <= waited < 0.5
    assert [d.level for d in diagnostics if 'no joint state' in d.message][0] == \
        DiagnosticStatus.WARN
    assert len(received['cmd']) == 2           # it says so; the plant's watchdog zeroes
    pubs['js'].publish(joint_state(['joint1', 'joint2'], [0.5, -0.5], [0.0, 0.0], 1.001))
    spin_until(lambda: len(received['cmd']) == 3)
    assert np.any(received['cmd'][2] != 0) and ctrl._guard.reason == ''   # contiguous: on


def test_skipped_states_are_the_gaps_between_answered_stamps():
    """The period is the smallest stamp step seen; a gap of k periods skipped k - 1 states."""
    skipped = SkippedStates()
    for t in (1.000, 1.001, 1.002, 1.006, 1.007, 1.010, 0.5, 0.501, 0.503):
        skipped.see(t)
    assert skipped.count == 3 + 2 + 1      # 1.003-1.005, 1.008-1.009, then anew: 0.502


def test_a_slow_controller_answers_the_newest_state_not_a_backlog(rig):
    """
    A controller slower than its states answers the newest one it has each time.

    Three states are answered one by one (the controller learns the period); then states
    come every 2 ms from a thread and each update takes at least 20 ms.  Kept in a queue
    (depth 10), each update would answer the oldest of the ten newest states; the
    newest-only subscription answers the newest sent when the update began, and counts
    the states in between as skipped.
    """
    ctrl, pubs, received, _ = rig
    period, count, law_step = 0.002, 300, ctrl._reg.step
    x, sent, newest = np.array([2.39, 0.86]), [-1], []

    def slow_step(*args):       # notes the newest state sent by then; past the third, slow
        newest.append(sent[-1])
        if len(newest) > 3:
            time.sleep(0.02)
        return law_step(*args)

    ctrl._reg.step = slow_step

    def send(k):
        t = 1.0 + period * k
        pubs['pose'].publish(pose(x, t))
        pubs['js'].publish(joint_state(['joint1', 'joint2'], [0.5, -0.5], [0.0, 0.0], t))
        sent.append(k)

    def spin(done, timeout=30.0):    # spun without pause: the updates are the test
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            ctrl.executor.spin_once(timeout_sec=0.01)
        assert done()

    for k in range(3):
        send(k)
        spin(lambda: len(received['label']) == k + 1)

    def feed():
        for k in range(3, count):
            send(k)
            time.sleep(period)

    feeder = threading.Thread(target=feed)
    feeder.start()
    spin(lambda: not feeder.is_alive() and newest[-1] == count - 1
         and len(received['label']) == len(newest))
    feeder.join()
    answered = [round((int(label[len(topics.ANSWERS):]) * 1e-9 - 1.0) / period)
                for label in received['label']]
    assert answered[:3] == [0, 1, 2]
    assert answered == sorted(set(answered))            # each answer newer than the last
    assert len(answered) < count / 5                    # one per update, not one per state
    assert max(n - a for a, n in zip(answered, newest)) <= 2     # delivery in flight
    assert ctrl._skipped.count == count - len(answered)
