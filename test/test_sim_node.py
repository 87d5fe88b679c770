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

"""The sim node as a process: topics, lockstep stepping, the watchdog, shutdown, bad parameters."""

import os
import pathlib
import signal
import time

from adaptive_regulator.core.models import PlanarArm
from adaptive_regulator.nodes import markers, topics
from builtin_interfaces.msg import Time
from conftest import wait_for
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from sim_bridge.arm_urdf import planar_arm_urdf
from sim_bridge.prebuilt_cdr import ArmMarkersCdr, joint_state_cdr, pose_cdr, PrebuiltCdr
from sim_bridge.sim_node import SimNode
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

pytestmark = pytest.mark.dds

PARAMS = str(pathlib.Path(__file__).resolve().parent.parent / 'config' / 'paper_two_link.yaml')
DT = 0.001  # time_step in PARAMS


def start_sim(processes, *overrides):
    """Start the sim node on PARAMS with ``name:=value`` overrides."""
    args = [arg for override in overrides for arg in ('-p', override)]
    return processes.python('-m', 'sim_bridge.sim_node', '--ros-args', '--params-file', PARAMS,
                            *args)


def test_the_prebuilt_messages_read_back_as_the_messages_they_stand_for():
    """Odd name lengths and frames: every alignment of the CDR layout is exercised."""
    ns = 1_234_567_891
    stamp = Time(sec=1, nanosec=234_567_891)
    q, qdot, effort = np.array([0.5, -1e-300]), np.array([np.pi, 2.0]), np.array([3.0, -4.5])
    names = ['j1', 'a_longer_joint']
    state = JointState(name=names, position=q.tolist(), velocity=qdot.tolist(),
                       effort=effort.tolist())
    state.header.stamp = stamp
    assert deserialize_message(joint_state_cdr(names).fill(ns, q, qdot, effort),
                               JointState) == state
    pose = PoseStamped()
    pose.header.stamp, pose.header.frame_id = stamp, 'camera'
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = 1.5, -2.0, 0.25
    assert deserialize_message(pose_cdr('camera').fill(ns, [1.5, -2.0, 0.25]),
                               PoseStamped) == pose
    assert deserialize_message(PrebuiltCdr().fill(ns), Clock) == Clock(clock=stamp)
    assert deserialize_message(joint_state_cdr([]).fill(0, [], [], []),
                               JointState) == JointState()
    points = np.random.default_rng(0).normal(size=(9, 3))       # the iiwa's: 7 joints
    template = ArmMarkersCdr('true', 'camera', 9)
    for points in (points, 2 * points):          # refilled, not only filled once
        expected = markers.array(markers.arm('true', 'camera', stamp, points))
        # Through rclpy's own bytes too: the colours are float32 on the wire.
        assert deserialize_message(template.fill(ns, points), MarkerArray) == \
            deserialize_message(serialize_message(expected), MarkerArray)


def step_of(msg):
    """Return the plant step of a stamped message."""
    return round((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9) / DT)


class Probe:
    """A test-side node that records states and poses and sends commands."""

    def __init__(self):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('probe', context=self.context)
        self.states, self.poses, self.clocks = [], [], []
        self.node.create_subscription(Clock, topics.CLOCK, self.clocks.append,
                                      topics.PUBLISH_QOS)
        self.node.create_subscription(JointState, topics.JOINT_STATES, self.states.append,
                                      topics.PUBLISH_QOS)
        self.node.create_subscription(PoseStamped, topics.POSE, self.poses.append,
                                      topics.PUBLISH_QOS)
        self.commands = self.node.create_publisher(Float64MultiArray, topics.COMMANDS,
                                                   topics.PUBLISH_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def send(self, effort):
        """Publish one effort command."""
        self.commands.publish(Float64MultiArray(data=[float(v) for v in effort]))

    def spin_until(self, predicate, timeout, what):
        """Spin until ``predicate()`` is truthy; fail after ``timeout`` seconds."""
        return wait_for(lambda: self.executor.spin_once(timeout_sec=0.005) or predicate(),
                        timeout, interval=0.0, what=what)

    def spin_for(self, seconds):
        """Spin for ``seconds`` (for checking that nothing happens)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)

    def close(self):
        """Destroy the node and shut the context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def probe(ros_env):
    """Yield a Probe on the test's private domain."""
    probe = Probe()
    yield probe
    probe.close()


def test_lockstep_waits_for_commands_and_steps_once_per_command(processes, probe):
    start_sim(processes, 'mode:=lockstep', 'lockstep_timeout:=30.0')
    # Before any command, state 0 is re-published and time stands still.
    probe.spin_until(lambda: len(probe.states) >= 3 and probe.poses, 30, 'state 0, three times')
    state, pose = probe.states[0], probe.poses[0]
    assert [step_of(m) for m in probe.states] == [0] * len(probe.states)
    assert list(state.name) == ['joint1', 'joint2']
    assert len(state.position) == len(state.velocity) == 2 and list(state.effort) == [0.0, 0.0]
    np.testing.assert_allclose(state.position, [0.5, -0.5], atol=1e-12)
    assert pose.header.frame_id == 'world' and step_of(pose) == 0
    tip = PlanarArm(2).forward_kinematics(np.array([0.5, -0.5]), np.array([1.80, 0.81]))
    np.testing.assert_allclose([pose.pose.position.x, pose.pose.position.y], tip, atol=1e-12)
    # Published once at start-up, and still delivered to a reader that comes later (transient
    # local, as robot_state_publisher offers it): the built-in arm's URDF.
    described, shown = [], []
    probe.node.create_subscription(String, topics.ROBOT_DESCRIPTION, described.append,
                                   topics.DESCRIPTION_QOS)
    probe.node.create_subscription(MarkerArray, topics.PLANT_MARKERS, shown.append, 10)
    probe.spin_until(lambda: described and shown, 10, 'the description and the true arm')
    assert described[0].data == planar_arm_urdf([1.80, 0.81], [3.0, 1.5], ['joint1', 'joint2'])
    true_arm = shown[-1].markers[0]
    assert true_arm.header.frame_id == 'world'
    np.testing.assert_allclose([true_arm.points[-1].x, true_arm.points[-1].y], tip, atol=1e-12)
    np.testing.assert_allclose([true_arm.points[2].x, true_arm.points[2].y],
                               1.80 * np.array([np.cos(0.5), np.sin(0.5)]), atol=1e-6)

    # The first command may be lost while the sim's subscription still matches ours.
    probe.spin_until(lambda: probe.send([0.0, 0.0]) or probe.spin_for(0.2)
                     or step_of(probe.states[-1]) > 0, 10, 'the first step')
    for i in range(20):
        k, effort = step_of(probe.states[-1]), [0.5 + i, -0.25 * i]
        probe.send(effort)
        probe.spin_until(lambda: step_of(probe.states[-1]) > k, 5, f'the step after {k}')
        assert step_of(probe.states[-1]) == k + 1
        assert list(probe.states[-1].effort) == effort  # lockstep applies the answer itself
    # Malformed commands are ignored, and nothing else advances the plant.
    probe.send([1.0])
    probe.send([float('nan'), 0.0])
    probe.send([float('inf'), float('-inf')])       # refused as NaN is, not saturated
    probe.spin_for(0.5)
    assert step_of(probe.states[-1]) == k + 1
    assert step_of(probe.poses[-1]) == k + 1  # pose_rate 1000 Hz: a pose every step


def test_the_monitor_copies_are_the_first_state_and_pose_of_each_10_ms(processes, probe):
    """monitor_rate 100 Hz: copies of the states and poses of steps 0, 10, 20, ... as sent."""
    watched = {topics.JOINT_STATES: [], topics.POSE: []}
    for topic, kind in ((topics.JOINT_STATES, JointState), (topics.POSE, PoseStamped)):
        probe.node.create_subscription(kind, topics.monitor_topic(topic), watched[topic].append,
                                       topics.MONITOR_QOS)
    start_sim(processes, 'mode:=lockstep', 'lockstep_timeout:=30.0', 'pose_latency_steps:=3')
    probe.spin_until(lambda: probe.states and probe.node.count_publishers(
        topics.monitor_topic(topics.POSE)), 30, 'state 0 and the copies offered')
    probe.spin_for(0.5)     # the plant's side of the match too (state 0's copy may be lost)
    # The first command may be lost while the sim's subscription still matches ours.
    probe.spin_until(lambda: probe.send([0.0, 0.0]) or probe.spin_for(0.2)
                     or step_of(probe.states[-1]) > 0, 10, 'the first step')
    while step_of(probe.states[-1]) < 35:
        k = step_of(probe.states[-1])
        probe.send([0.5, -0.5])
        probe.spin_until(lambda: step_of(probe.states[-1]) > k, 5, f'the step after {k}')
    probe.spin_for(0.2)
    for topic, full in ((topics.JOINT_STATES, probe.states), (topics.POSE, probe.poses)):
        copies = watched[topic]
        assert [step_of(m) for m in copies] in ([0, 10, 20, 30], [10, 20, 30]), topic
        sent = {step_of(m): m for m in full}
        assert all(m == sent[step_of(m)] for m in copies), topic


def test_a_huge_command_is_saturated_like_a_drive_and_the_arm_answers_the_next(processes,
                                                                               probe):
    sim = start_sim(processes, 'mode:=lockstep', 'lockstep_timeout:=30.0')
    probe.spin_until(lambda: probe.send([0.0, 0.0]) or probe.spin_for(0.2)
                     or (probe.states and step_of(probe.states[-1]) > 0), 30, 'the first step')
    k = step_of(probe.states[-1])
    probe.send([1e308, -1e308])
    probe.spin_until(lambda: step_of(probe.states[-1]) > k, 5, 'the saturated step')
    state = probe.states[-1]
    assert list(state.effort) == [500.0, -200.0]         # effort_limits of the sim section
    assert np.isfinite(state.position).all() and np.isfinite(state.velocity).all()
    probe.send([1.0, -2.0])
    probe.spin_until(lambda: step_of(probe.states[-1]) > k + 1, 5, 'the next step')
    assert list(probe.states[-1].effort) == [1.0, -2.0]
    assert np.isfinite(probe.states[-1].position).all()
    processes.stop(sim)
    assert 'saturated at the effort limits [500.0, 200.0]' in sim.stdout.read()


def test_a_diverging_simulation_stops_with_exit_1_and_publishes_no_nan(processes, probe,
                                                                       tmp_path):
    # The built-in arm's URDF has no <limit effort>: a URDF arm without limits saturates
    # nothing, so an absurd command reaches the physics.
    urdf = tmp_path / 'arm.urdf'
    urdf.write_text(planar_arm_urdf([1.8, 0.81], [3.0, 1.5], ['joint1', 'joint2']))
    sim = start_sim(processes, 'mode:=lockstep', 'lockstep_timeout:=30.0',
                    f'urdf_path:={urdf}', 'tip_link:=link2', 'tool_offset:=[0.81, 0.0, 0.0]')
    probe.spin_until(lambda: probe.send([0.0, 0.0]) or probe.spin_for(0.2)
                     or (probe.states and step_of(probe.states[-1]) > 0), 30, 'the first step')
    probe.send([1e308, -1e308])
    assert sim.wait(timeout=20) == 1
    probe.spin_for(0.3)
    assert all(np.isfinite(m.position).all() and np.isfinite(m.velocity).all()
               for m in probe.states)
    assert 'the simulation diverged' in sim.stdout.read()


def test_a_urdf_the_physics_cannot_integrate_stops_the_plant(processes, probe):
    # pybullet_data's xArm6 spins joint6 up under 0.02 N m at this step (PyBullet zeroes
    # two links' inertias): 2.6 rad/s after 2 ms, 350 rad/s after 4 ms, then 1e9 rad/s.
    zeros = '[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]'
    sim = start_sim(processes, 'mode:=lockstep', 'lockstep_timeout:=30.0', 'gravity:=9.81',
                    'urdf_path:=pybullet_data/xarm/xarm6_robot.urdf', 'tip_link:=link6',
                    *(f'{name}:={zeros}' for name in ('initial_positions', 'initial_velocities',
                                                      'coulomb_friction', 'viscous_friction')))
    command = [0.0] * 5 + [0.02]
    probe.spin_until(lambda: probe.send(command) or probe.spin_for(0.2)
                     or (probe.states and step_of(probe.states[-1]) > 0), 30, 'the first step')
    probe.spin_until(lambda: probe.send(command) or probe.spin_for(0.05)
                     or sim.poll() is not None, 30, 'the plant stopping')
    assert sim.wait() == 1
    assert all(np.abs(m.velocity).max() <= 100.0 for m in probe.states)
    log = sim.stdout.read()
    assert 'the simulation diverged at step 3 ' in log and 'the energy grew by ' in log, log
    assert "joint 'joint6' moves at" in log and 'try a smaller time_step' in log, log


def drive(probe, effort, steps):
    """Answer ``steps`` lockstep states with ``effort``."""
    for _ in range(steps):
        k = step_of(probe.states[-1])
        probe.send(effort)
        probe.spin_until(lambda: step_of(probe.states[-1]) > k, 10, f'the step after {k}')


def test_a_joint_beyond_its_velocity_limit_is_a_protective_stop_until_reset(processes, probe):
    """The paper arm at its effort limits for 1 s: held at rest past 100 rad/s, not dead."""
    reports = []
    probe.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, reports.append, 10)
    reset = probe.node.create_client(Trigger, '/sim/reset')
    sim = start_sim(processes, 'mode:=lockstep', 'lockstep_timeout:=30.0')
    probe.spin_until(lambda: probe.send([0.0, 0.0]) or probe.spin_for(0.2)
                     or (probe.states and step_of(probe.states[-1]) > 0), 30, 'the first step')
    first = len(probe.states)
    drive(probe, [1e9, -1e9], 1000)                 # saturated at [500, 200] N m
    states = probe.states[first:]
    assert sim.poll() is None
    assert all(np.isfinite(m.position).all() and np.isfinite(m.velocity).all() for m in states)
    speeds = [np.abs(m.velocity).max() for m in states]
    stop = next(i for i, v in enumerate(speeds) if v == 0.0)
    assert 50.0 < max(speeds) <= 100.0 and stop > 50
    held = states[stop:]
    assert len(held) > 500 and all(m.position == held[0].position and not any(m.velocity)
                                   for m in held)
    assert all(list(m.effort) == [0.0, 0.0] for m in held[1:])
    probe.spin_until(lambda: any(s.level == DiagnosticStatus.ERROR for r in reports
                                 for s in r.status), 10, 'the ERROR on /diagnostics')
    status = next(s for r in reports for s in r.status if s.level == DiagnosticStatus.ERROR)
    assert status.message.startswith("protective stop: joint 'joint2' moves at ")
    assert status.message.endswith('; call ~/reset')
    probe.spin_until(lambda: reset.service_is_ready(), 10, 'the ~/reset service')
    answers = []
    for _ in range(2):
        future = reset.call_async(Trigger.Request())
        probe.spin_until(future.done, 10, 'the reset answer')
        answers.append(future.result())
    assert answers[0].success and answers[0].message.startswith('resumed at t = ')
    assert not answers[1].success and answers[1].message == 'no protective stop to reset'
    drive(probe, [1.0, 0.0], 5)
    assert probe.states[-1].velocity[0] > 0.0       # it moves again, from rest
    processes.stop(sim)
    log = sim.stdout.read()
    assert log.count('protective stop at t = ') == 1, log
    assert 'held at rest and commands are ignored until /sim/reset (std_srvs/Trigger)' in log


def test_lockstep_start_waits_for_subscribers_and_pose_latency(processes, probe):
    start_sim(processes, 'mode:=lockstep', 'wait_for_subscribers:=2', 'pose_latency_steps:=3',
              'pose_rate:=500.0', 'clock_rate:=250.0')
    probe.spin_until(lambda: probe.states, 30, 'state 0')
    probe.spin_until(lambda: probe.send([1.0, 1.0]) or probe.spin_for(0.1)
                     or probe.commands.get_subscription_count(), 10, 'the sim subscribing')
    probe.spin_for(0.5)
    assert step_of(probe.states[-1]) == 0  # one subscriber of /joint_states, two wanted
    probe.node.create_subscription(JointState, topics.JOINT_STATES, lambda _: None,
                                   topics.PUBLISH_QOS)
    probe.spin_until(lambda: probe.send([1.0, 1.0]) or probe.spin_for(0.2)
                     or step_of(probe.states[-1]) > 0, 10, 'the first step')
    while step_of(probe.states[-1]) < 12:
        k = step_of(probe.states[-1])
        probe.send([1.0, 1.0])
        probe.spin_until(lambda: step_of(probe.states[-1]) > k, 5, f'the step after {k}')
    # A pose every second step, measured 3 steps before (state 0 before that).
    probe.spin_until(lambda: step_of(probe.poses[-1]) == 9, 5, 'the pose published at step 12')
    positions = {step_of(m): np.array(m.position) for m in probe.states}
    model, lengths = PlanarArm(2), np.array([1.80, 0.81])
    published = [m for m in probe.poses if m.header.stamp.sec or m.header.stamp.nanosec]
    assert [step_of(m) for m in published] == [1, 3, 5, 7, 9]
    # /clock every fourth step, stamped as that step's joint state.

    def clock_steps():
        return sorted({round((m.clock.sec + m.clock.nanosec * 1e-9) / DT) for m in probe.clocks})

    probe.spin_until(lambda: 12 in clock_steps(), 5, '/clock of step 12')
    assert clock_steps() == [0, 4, 8, 12]
    for pose in published:
        tip = model.forward_kinematics(positions[step_of(pose)], lengths)
        np.testing.assert_allclose([pose.pose.position.x, pose.pose.position.y], tip, atol=1e-12)


def test_realtime_watchdog_zeroes_the_effort(processes, probe):
    launched = time.monotonic()
    start_sim(processes, 'mode:=realtime', 'command_timeout:=0.05')
    probe.spin_until(lambda: probe.states, 30, 'a joint state')
    probe.spin_until(lambda: probe.send([2.0, -1.0]) or list(probe.states[-1].effort)
                     == [2.0, -1.0], 10, 'the command applied')
    probe.spin_until(lambda: list(probe.states[-1].effort) == [0.0, 0.0], 5,
                     'zero effort after the commands stop')
    # Paced to the wall clock: a loaded machine may fall behind (so no lower bound but
    # "it runs"), never run ahead: simulated time stays below the wall time since the
    # launch, which the probe's own lag only lowers.  (A rate over 0.5 s of arrivals was
    # 1.92 once in a fresh clone: the probe had caught up on states it got late.)  A
    # free-running plant would step many times faster.
    first = step_of(probe.states[-1])
    probe.spin_for(0.5)
    assert step_of(probe.states[-1]) > first
    assert step_of(probe.states[-1]) * DT < time.monotonic() - launched


def test_realtime_holds_the_arm_at_q0_until_the_first_answer(processes, probe):
    """A controller 0.5 s late finds the iiwa where lockstep starts: state 0 answers, at q0."""
    iiwa = str(pathlib.Path(PARAMS).with_name('kuka_iiwa.yaml'))     # time_step 1 ms too
    processes.python('-m', 'sim_bridge.sim_node', '--ros-args', '--params-file', iiwa,
                     '-p', 'mode:=realtime')
    probe.spin_until(lambda: probe.states, 30, 'state 0')
    probe.spin_for(0.5)                         # under gravity, joint 4 would fall 0.1 rad
    held = list(probe.states)
    q0 = [0.0, 0.3, 0.0, -0.6, 0.0, 0.4, 0.0]   # initial_positions of the iiwa's sim
    assert len(held) > 10 and {step_of(m) for m in held} == {0}
    for msg in held:
        np.testing.assert_allclose(msg.position, q0, atol=1e-6)
        np.testing.assert_allclose(msg.velocity, 0.0, atol=1e-6)
    answer = Float64MultiArray(data=[0.1] * 7)
    answer.layout.dim.append(MultiArrayDimension(label=f'{topics.ANSWERS}0'))
    probe.spin_until(lambda: probe.commands.publish(answer) or probe.spin_for(0.05)
                     or step_of(probe.states[-1]) > 0, 10, 'the first step')
    probe.spin_until(lambda: step_of(probe.states[-1]) > 100, 10, 'the steps on the clock')
    steps = [step_of(m) for m in probe.states]
    assert set(steps[:steps.index(1)]) == {0}   # held until the answer, then stepped on
    first = probe.states[steps.index(1)]        # the state after the first answered one
    assert list(first.effort) == [0.1] * 7      # stepped with the answer to state 0
    np.testing.assert_allclose(first.position, q0, atol=1e-3)     # one step from q0


def test_duration_ends_the_process_cleanly(processes, probe):
    sim = start_sim(processes, 'mode:=realtime', 'duration:=0.5')
    probe.spin_until(lambda: probe.send([0.0, 0.0]) or probe.spin_for(0.05)
                     or (probe.states and step_of(probe.states[-1]) > 0), 30, 'the start')
    assert sim.wait(timeout=30) == 0
    assert 'duration reached at t = 0.500 s' in sim.stdout.read()


def test_sigterm_shuts_down_cleanly(processes, probe):
    sim = start_sim(processes, 'mode:=lockstep')
    probe.spin_until(lambda: probe.states, 30, 'state 0')
    assert processes.stop(sim, signal.SIGTERM) == 0


@pytest.mark.parametrize('override, name', [
    ('link_masses:=[-3.0, 1.5]', 'link_masses'),
    ('link_lengths:=[1.8]', 'link_lengths'),
    ('mode:=fast', 'mode'),
    ('time_step:=1.0', 'time_step'),
    ('joint_names:=[a, b]', "joint_names: not a parameter of 'sim'; it was renamed 'joints'"),
    ('clock_rate:=2000.0', 'clock_rate'),
    ('pose_rat:=10.0', "pose_rat: not a parameter of 'sim'; did you mean 'pose_rate'?"),
])
def test_bad_parameter_exits_nonzero_naming_it(processes, override, name):
    sim = start_sim(processes, override)
    assert sim.wait(timeout=30) != 0
    output = sim.stdout.read()
    assert name in output and 'not starting' in output, output


def test_a_catch_up_step_after_a_blocked_publish_judges_the_command_again(ros_env,
                                                                          monkeypatch):
    """A publish that blocks (docs/nodes.md) does not let a tick apply an aged command."""
    context = Context()
    rclpy.init(context=context)
    sim = SimNode(context=context, cli_args=['--ros-args', '--params-file', PARAMS,
                                             '-p', 'mode:=realtime',
                                             '-p', 'command_timeout:=0.05',
                                             '-p', 'wait_for_subscribers:=0'])
    try:
        applied = []
        step, publish = sim.arm.step, sim.state_pub.publish
        monkeypatch.setattr(sim.arm, 'step', lambda effort: applied.append(list(effort)) or
                            step(effort))

        def answer(effort, k):
            command = Float64MultiArray(data=effort)
            command.layout.dim.append(MultiArrayDimension(label=f'{topics.ANSWERS}{k}'))
            sim.on_command(command)

        answer([1.0, 1.0], 0)                # releases the held arm: step 1
        # Each state's publish takes longer than command_timeout, as a blocked one did.
        monkeypatch.setattr(sim.state_pub, 'publish', lambda msg: time.sleep(0.06) or
                            publish(msg))
        answer([2.0, -1.0], sim.stepping.stamp_ns())
        sim.stepping.anchor = time.monotonic() - 5 * DT      # steps 2-5 due at the tick
        sim.on_tick()
        assert applied == [[1.0, 1.0], [2.0, -1.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    finally:
        sim.destroy_node()
        rclpy.try_shutdown(context=context)
