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

"""
The PyBullet plant node: joint states, end-effector pose and /clock out, efforts in.

'realtime' paces the steps to the wall clock.  'lockstep' publishes state k and
steps when the command answering it arrives (the command names the state's
stamp; a bare one answers the state before it); simulated time starts once
wait_for_subscribers subscribers of /joint_states are matched and every
reliable reader has acknowledged a copy of state 0, so discovery costs none
and a recorder's bag starts at t = 0.  In both modes a command older than
command_timeout is replaced by zero effort.  The rules are those of
stepping.Stepping; this node turns messages and timers into its events.
"""

from collections import deque
import math
import sys
import time

from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.core.urdf_model import check_xml, rpy_matrix
from adaptive_regulator.nodes import markers, topics
from adaptive_regulator.nodes.arguments import node_arguments
from adaptive_regulator.nodes.parameters import declare_table
from adaptive_regulator.nodes.spin import spin_node
from adaptive_regulator.params.build import plant_from_params, schedule_from_params, urdf_file
from adaptive_regulator.params.schema import PLANT_NODE, PLANT_PARAMS
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
import numpy as np
import pybullet
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from .arm_urdf import robot_description
from .prebuilt_cdr import ArmMarkersCdr, joint_state_cdr, pose_cdr, PrebuiltCdr
from .pybullet_arm import PyBulletArm
from .stepping import MAX_LAG_STEPS, Stepping

WAIT_PERIOD = 0.1      # [s] lockstep: re-publish state 0 until a controller answers
ACK_POLL = 0.01        # [s] lockstep: wait per tick for the readers' acks of state 0
STATE0_ACK_TIMEOUT = 10.0  # [s] lockstep: then start without them
DIAGNOSTICS_PERIOD = 1.0   # [s, wall clock] between /diagnostics reports
PROGRESS_PERIOD = 5.0  # [s simulated] between progress logs
# The parts of a step's cost, timed apart (docs/performance.md, "The plant's step").
COST_PARTS = ('physics', 'measure', 'pose', 'state', 'joint_states', 'clock', 'monitors',
              'markers')


def load_arm(values, plant, q0, qdot0, dt):
    """
    Return the PyBulletArm of plant parameter values: their URDF, or the built-in arm.

    A URDF arm keeps its joints' <limit effort>; the built-in one gets effort_limits.
    """
    try:
        if values['urdf_path']:
            return PyBulletArm(urdf_file(values['urdf_path']), values['tip_link'],
                               values['tool_offset'], [0.0, 0.0, -values['gravity']], plant,
                               q0, qdot0, dt, values['gui'])
        arm = PyBulletArm.planar(plant, values['joints'], q0, qdot0, dt, values['gui'])
    except pybullet.error as err:
        if values['urdf_path']:     # PyBullet says no more than 'Cannot load URDF file.'
            check_xml(urdf_file(values['urdf_path']))
        raise ConfigError('urdf_path', f"cannot load '{values['urdf_path']}': {err}") from err
    arm.effort_limits = np.asarray(values['effort_limits'], dtype=float)
    return arm


class SimNode(Node):
    """Steps a PyBulletArm and closes the loop over /joint_states and the effort commands."""

    def __init__(self, **kwargs):
        super().__init__(PLANT_NODE, **kwargs)
        values = declare_table(self, PLANT_PARAMS, kwargs.get('cli_args'))   # schema-checked
        plant, q0, qdot0, self.dt = plant_from_params(values)
        schedule = schedule_from_params(values)
        self.mode = values['mode']
        self.pose_every, self.clock_every = schedule.pose_every, schedule.clock_every
        self.wait_for_subscribers = values['wait_for_subscribers']
        self.progress_every = max(1, round(PROGRESS_PERIOD / self.dt))
        self.pose_noise_std = values['pose_noise_std']
        self.pose_frame_id = values['pose_frame_id']
        self.rng = np.random.default_rng(values['noise_seed'])
        self.poses = deque(maxlen=values['pose_latency_steps'] + 1)
        self.arm = load_arm(values, plant, q0, qdot0, self.dt)
        self.max_joint_speed = values['max_joint_speed']
        self.joint_names = self.arm.joint_names
        self.camera_rotation = rpy_matrix(values['camera_rpy'])
        self.finished = Future()

        self.stepping = Stepping(self.mode, self.arm.n, self.dt, values['command_timeout'],
                                 values['lockstep_timeout'], schedule.last_step)
        self.effort = np.zeros(self.arm.n)      # applied during the step that led to state k
        self.zero_effort = np.zeros(self.arm.n)
        self.saturated = 0                      # commands clipped at the effort limits
        self.state0_delivered = False           # lockstep: every reader acknowledged state 0
        self.ack_deadline = None                # lockstep: start without the acks after it
        self.exit_code = 0
        self.protective_stop = ''               # why the arm is held, until ~/reset
        self.protective_stops = 0
        self.longest_publish = 0.0              # [s] one step's publishes, since the last report
        self.costs = dict.fromkeys(COST_PARTS, 0)   # [ns] each part's time, summed
        self.published_states = 0               # the states the costs are over (copies too)
        self.progress_mark = (0, time.monotonic())
        self._create_interfaces(values)
        self.get_logger().info(
            f'mode {self.mode}, dt {self.dt} s, joints {self.joint_names}, friction '
            f"'{plant.friction_model}', pose every {self.pose_every} steps")
        held = '' if self.mode == 'lockstep' else ', holding the arm at its initial state'
        self.get_logger().info(f'waiting for a controller (and {self.wait_for_subscribers} '
                               f'subscriber(s) of {topics.JOINT_STATES}){held}')
        self.measure()
        self.publish()

    def _create_interfaces(self, values):
        """Create the publishers, the command subscription and the timers."""
        # One serialized message per topic, refilled every step.
        self.clock_cdr, self.pose_cdr = PrebuiltCdr(), pose_cdr(self.pose_frame_id)
        self.state_cdr = joint_state_cdr(self.joint_names)
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, topics.PUBLISH_QOS)
        self.pose_pub = self.create_publisher(PoseStamped, topics.POSE, topics.PUBLISH_QOS)
        self.state_pub = self.create_publisher(JointState, topics.JOINT_STATES, topics.PUBLISH_QOS)
        self.pose_monitor = topics.Monitor(self, PoseStamped, topics.POSE, values['monitor_rate'])
        self.state_monitor = topics.Monitor(self, JointState, topics.JOINT_STATES,
                                            values['monitor_rate'])
        topics.subscribe_decoded(self, Float64MultiArray, topics.COMMANDS, self.on_command,
                                 topics.SENSOR_QOS)
        period = self.dt if self.mode == 'realtime' else min(WAIT_PERIOD,
                                                             values['lockstep_timeout'])
        self.timer = self.create_timer(period, self.on_tick)
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self.diag_mark = (time.monotonic(), 0, 0, 0)    # wall time, missed, zero steps, k
        self.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics)
        # What robot_state_publisher turns into /tf with /joint_states (docs/nodes.md#sim),
        # and the true arm as markers for viewers without /tf: a timer, off the step path.
        self.create_publisher(String, topics.ROBOT_DESCRIPTION, topics.DESCRIPTION_QOS).publish(
            String(data=robot_description(values)))
        self.create_service(Trigger, '~/reset', self.on_reset)
        self.marker_pub = self.create_publisher(MarkerArray, '~/markers', markers.DEPTH)
        self.markers_cdr = ArmMarkersCdr('true', self.pose_frame_id, self.arm.n + 2)
        self.create_timer(1.0 / markers.RATE, self.publish_markers)

    @property
    def k(self):
        """Return the index of the current state."""
        return self.stepping.k

    def on_command(self, msg):
        """Keep the newest valid command; in lockstep it answers the last state: step."""
        # math.isfinite over the values: a NumPy call costs more at this size.  NaN and
        # Inf alike: a drive saturating Inf at its limit would hide a controller's fault.
        if len(msg.data) != len(self.effort) or not all(map(math.isfinite, msg.data)):
            self.get_logger().warn(f'ignoring the command {list(map(float, msg.data))} (need '
                                   f'{len(self.effort)} finite values)', throttle_duration_sec=2.0)
            return
        started = self.stepping.started
        # Saturated at the limits, as a drive does (np.clip copies: rosbags may share its buffer).
        limits = self.arm.effort_limits
        command = np.clip(msg.data, -limits, limits)
        if not np.array_equal(command, msg.data):
            self.saturated += 1
            self.get_logger().warn(f'command {np.round(msg.data, 3).tolist()} N m saturated at '
                                   f'the effort limits {limits.tolist()} ({self.saturated} so '
                                   'far)', throttle_duration_sec=2.0)
        answers = topics.answered_stamp(msg)
        if answers is None and not self.stepping.bare:
            self.get_logger().warn('the commands name no joint-state stamp: lockstep pairs '
                                   'them by arrival, which can slip by a step (docs/nodes.md, '
                                   '"Modes")')
        # Real time: the copies of state 0 go out every period, so a match suffices.
        ready = self.state0_delivered if self.mode == 'lockstep' else started or \
            self.state_pub.get_subscription_count() >= self.wait_for_subscribers
        efforts = self.stepping.on_command(command, time.monotonic(), ready, answers)
        if self.stepping.started and not started:
            self.progress_mark = (self.k, time.monotonic())
            self.get_logger().info('controller answered; simulated time starts')
        self.advance(efforts)

    def on_tick(self):
        """Re-publish state 0, time out a missing answer, or run the real-time steps due."""
        timeouts, anchored = self.stepping.lockstep_timeouts, self.stepping.re_anchored
        efforts, republish = self.stepping.on_tick(time.monotonic())
        if republish and (self.mode == 'realtime' or not self.holding_state0()):
            self.publish()
        if self.stepping.lockstep_timeouts > timeouts:
            self.get_logger().warn(f'no command within lockstep_timeout '
                                   f'({self.stepping.lockstep_timeout} s); stepping on the '
                                   'watchdog', throttle_duration_sec=2.0)
        if self.stepping.re_anchored > anchored:
            self.get_logger().warn(f'more than {MAX_LAG_STEPS} steps behind real time; '
                                   're-anchoring', throttle_duration_sec=2.0)
        self.advance(efforts)

    def holding_state0(self):
        """
        Lockstep start-up: return whether to hold state 0 back while its acks are awaited.

        A reader counts as matched on the writer's side before its own side has matched
        the writer, and a volatile reader never gets what was sent before that: time
        starting on the controller's first answer left the recorder without state 0
        (docs/recording.md).  So once enough readers are matched, one more copy goes
        out and no other until every reliable reader acknowledged it, its pose and
        /clock (a new copy would be unacknowledged again); only then does an answer
        start time.  The acks come with the writer's next heartbeat (0.1 s with the
        project's Fast DDS profile, nodes/fastdds_profiles.xml).  After
        STATE0_ACK_TIMEOUT time starts without them, with a warning.
        """
        if self.state0_delivered:
            return False
        now = time.monotonic()
        if self.ack_deadline is None:
            if self.state_pub.get_subscription_count() >= self.wait_for_subscribers:
                self.ack_deadline = now + STATE0_ACK_TIMEOUT     # this copy reaches them all
            return False
        wait = Duration(seconds=ACK_POLL)
        if all(pub.wait_for_all_acked(wait)
               for pub in (self.state_pub, self.pose_pub, self.clock_pub)):
            self.state0_delivered = True
            self.get_logger().info('state 0 acknowledged by every reliable reader; the next '
                                   'answer starts time')
        elif now > self.ack_deadline:
            self.state0_delivered = True
            self.get_logger().warn(f'a reliable reader of {topics.JOINT_STATES}, its pose or '
                                   f'/clock did not acknowledge state 0 within '
                                   f'{STATE0_ACK_TIMEOUT} s; starting anyway (it may miss '
                                   'the first states)')
        return not self.state0_delivered

    def advance(self, efforts):
        """
        Apply each effort for one step, then measure and publish the new state.

        A real-time catch-up step after the first judges the command again when it is
        applied: the publish before it can block for seconds (a reader killed while it
        held its shared-memory port's lock, docs/nodes.md, "A publish that blocks"),
        and the command judged at the tick's start must not be applied that late.
        """
        for i, effort in enumerate(efforts):
            if i and self.mode == 'realtime':
                effort = self.stepping.watchdog_effort(time.monotonic())
            if self.protective_stop:
                effort = self.zero_effort        # held: the arm stays at rest, time goes on
            else:
                began = time.perf_counter_ns()
                self.arm.step(effort)
                self.costs['physics'] += time.perf_counter_ns() - began
                failure = self.arm.physics_failure()
                if failure:
                    self.stop_diverged(failure, effort)
                    return
                self.check_speed()
            self.stepping.stepped()
            self.effort = effort
            self.measure()
            self.publish()
            if self.k - self.progress_mark[0] >= self.progress_every:
                wall = time.monotonic() - self.progress_mark[1]
                factor = (self.k - self.progress_mark[0]) * self.dt / wall
                self.get_logger().info(f't = {self.k * self.dt:.1f} s, real-time factor '
                                       f'{factor:.2f}')
                self.progress_mark = (self.k, time.monotonic())
        if efforts and self.stepping.finished and not self.finished.done():
            self.get_logger().info(f'duration reached at t = {self.k * self.dt:.3f} s')
            costs = ', '.join(f'{part} {us:.1f}' for part, us in self.step_costs().items())
            self.get_logger().info(f'cost per state [us]: {costs}')
            self.timer.cancel()
            self.finished.set_result(True)

    def publish_diagnostics(self):
        """Report the loop's health once a second, as a ros2_control loop reports overruns."""
        s = self.stepping
        now = time.monotonic()
        last, missed0, zero0, k0 = self.diag_mark
        self.diag_mark = (now, s.missed(), s.zero_steps, s.k)
        rates = {'missed_periods_per_s': (s.missed() - missed0) / (now - last),
                 'zero_effort_steps_per_s': (s.zero_steps - zero0) / (now - last),
                 'real_time_factor': (s.k - k0) * self.dt / (now - last),
                 'longest_publish_ms': 1e3 * self.longest_publish}
        self.longest_publish = 0.0          # per report: a blocked publish shows once
        status = DiagnosticStatus(name=f'{self.get_name()}: plant', hardware_id='sim_bridge',
                                  level=DiagnosticStatus.OK, message='stepping')
        if self.protective_stop:
            status.level = DiagnosticStatus.ERROR
            status.message = f'protective stop: {self.protective_stop}; call ~/reset'
        elif rates['missed_periods_per_s'] or rates['zero_effort_steps_per_s']:
            status.level, status.message = DiagnosticStatus.WARN, 'late or missing commands'
        counts = {'step': s.k, 'missed_periods': s.missed(), 'zero_effort_steps': s.zero_steps,
                  'late_answers': s.late, 'late_answer_steps_max': s.lag_max,
                  'dropped_answers': s.dropped,
                  'bare_commands': s.bare, 'lockstep_timeouts': s.lockstep_timeouts,
                  'saturated_commands': self.saturated,
                  'protective_stops': self.protective_stops}
        status.values = [KeyValue(key=k, value=f'{v:.3f}') for k, v in rates.items()] + \
            [KeyValue(key=k, value=str(v)) for k, v in counts.items()]
        status.values += [KeyValue(key=f'cost_{part}_us', value=f'{us:.1f}')
                          for part, us in self.step_costs().items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)

    def check_speed(self):
        """
        Stop protectively if a joint is beyond its velocity limit, as a real arm does.

        The arm is held at rest where it is and the commands are ignored until
        ~/reset; the plant stays up and keeps publishing (docs/nodes.md#protective-stop).
        """
        why = self.arm.over_speed(self.max_joint_speed)
        if not why:
            return
        self.protective_stop = why
        self.protective_stops += 1
        self.arm.hold(self.arm.state()[0])
        self.get_logger().error(f'protective stop at t = {(self.k + 1) * self.dt:.3f} s: {why}; '
                                'the arm is held at rest and commands are ignored until '
                                f'{self.get_fully_qualified_name()}/reset (std_srvs/Trigger)')

    def on_reset(self, _, response):
        """~/reset: end a protective stop; the arm resumes from rest where it was held."""
        response.success = bool(self.protective_stop)
        if not response.success:
            response.message = 'no protective stop to reset'
            return response
        self.protective_stop = ''
        self.arm.hold(self.arm.state()[0])
        response.message = f'resumed at t = {self.k * self.dt:.3f} s'
        self.get_logger().info(f'protective stop reset: {response.message}')
        return response

    def stop_diverged(self, failure, effort):
        """Stop with exit code 1, publishing nothing more: the physics failed."""
        self.get_logger().error(f'the simulation diverged at step {self.k + 1} '
                                f'(t = {(self.k + 1) * self.dt:.3f} s, effort '
                                f'{np.round(effort, 4).tolist()} N m): {failure}; stopping')
        self.exit_code = 1
        self.timer.cancel()
        if not self.finished.done():
            self.finished.set_result(False)

    def step_costs(self):
        """Return each part's mean time per published state [us], since the start."""
        return {part: ns * 1e-3 / max(1, self.published_states)
                for part, ns in self.costs.items()}

    def measure(self):
        """Record the (noisy) tip position of state k for the delayed pose."""
        began = time.perf_counter_ns()
        noise = self.rng.normal(0.0, self.pose_noise_std, 3)
        position = self.camera_rotation @ self.arm.end_effector_position()
        self.poses.append((self.k, position + noise))
        self.costs['measure'] += time.perf_counter_ns() - began

    def publish(self):
        """Publish the pose (on its steps), the joint state of step k, /clock, the monitors."""
        began = time.monotonic()        # an answer to state k is younger than this
        clock, costs = time.perf_counter_ns, self.costs
        t0 = clock()
        now_ns = self.stepping.stamp_ns()
        pose_ns = None
        if self.k % self.pose_every == 0:
            measured_k, position = self.poses[0]  # pose_latency_steps ago (or state 0)
            pose_ns = self.stepping.stamp_ns(measured_k)
            pose = self.pose_cdr.fill(pose_ns, position)
            self.pose_pub.publish(pose)
        t1 = clock()
        state = self.state_cdr.fill(now_ns, *self.arm.state(), self.effort)
        t2 = clock()
        self.state_pub.publish(state)
        t3 = clock()
        self.stepping.published(time.monotonic(), began)
        # Last: no node here waits on /clock or the monitors, and the controller on the state.
        if self.k % self.clock_every == 0:
            self.clock_pub.publish(self.clock_cdr.fill(now_ns))
        t4 = clock()
        if pose_ns is not None and self.pose_monitor.due(pose_ns):
            self.pose_monitor.publish(pose)
        if self.state_monitor.due(now_ns):
            self.state_monitor.publish(state)
        t5 = clock()
        costs['pose'] += t1 - t0
        costs['state'] += t2 - t1
        costs['joint_states'] += t3 - t2
        costs['clock'] += t4 - t3
        costs['monitors'] += t5 - t4
        self.published_states += 1
        self.longest_publish = max(self.longest_publish, time.monotonic() - began)

    def publish_markers(self):
        """Publish the true arm, in the pose's frame, as the camera sees it."""
        began = time.perf_counter_ns()
        points = self.arm.chain_points() @ self.camera_rotation.T
        self.marker_pub.publish(self.markers_cdr.fill(self.stepping.stamp_ns(), points))
        self.costs['markers'] += time.perf_counter_ns() - began

    def destroy_node(self):
        """Close the PyBullet client, then destroy the node."""
        self.arm.close()
        super().destroy_node()


def main(args=None):
    """Run the plant until its duration is reached or it is signalled; return the exit code."""
    code = node_arguments('sim', __doc__.split('\n\n')[0].strip(),
                          sys.argv if args is None else args)
    if code is not None:
        return code
    return spin_node(SimNode, PLANT_NODE, args)


if __name__ == '__main__':
    sys.exit(main())
