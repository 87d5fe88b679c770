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
steps when the command answering it arrives (Float64MultiArray has no stamp, so
the first command after state k answers it).  Simulated time starts with the
first command received once wait_for_subscribers subscribers of /joint_states
are matched (state 0 is re-published until then), so discovery costs none.  A
step whose answer does not come within lockstep_timeout proceeds without it (an
answer arriving later then counts for the next state).  In both modes a command
older than command_timeout is replaced by zero effort.
"""

from collections import deque
import math
import sys
import time

from adaptive_regulator import topics
from adaptive_regulator.node_main import spin_node
from adaptive_regulator.params import plant_from_params, PLANT_NODE, PLANT_PARAMS
from adaptive_regulator.regulator import ConfigError
from adaptive_regulator.ros_params import declare_table
from adaptive_regulator.urdf_model import rpy_matrix, urdf_file
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
import numpy as np
import pybullet
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from .pybullet_arm import PyBulletArm

MODES = ('realtime', 'lockstep')
WAIT_PERIOD = 0.1      # [s] lockstep: re-publish state 0 until a controller answers
MAX_LAG_STEPS = 10     # realtime: catch up at most this many steps, then re-anchor
PROGRESS_PERIOD = 5.0  # [s simulated] between progress logs


def stamp(nanoseconds):
    """Return a builtin_interfaces/Time for a count of nanoseconds."""
    return Time(sec=nanoseconds // 10 ** 9, nanosec=nanoseconds % 10 ** 9)


class SimNode(Node):
    """Steps a PyBulletArm and closes the loop over /joint_states and the effort commands."""

    def __init__(self, **kwargs):
        super().__init__(PLANT_NODE, **kwargs)
        values = declare_table(self, PLANT_PARAMS)
        plant, q0, qdot0, self.dt = plant_from_params(values)
        self.mode = values['mode']
        if self.mode not in MODES:
            raise ConfigError('mode', f"'{self.mode}' is not one of {MODES}")
        self.pose_every = round(1.0 / (values['pose_rate'] * self.dt))
        if self.pose_every < 1:
            raise ConfigError('pose_rate', f"{values['pose_rate']} Hz exceeds 1 / time_step")
        self.command_timeout = values['command_timeout']
        self.lockstep_timeout = values['lockstep_timeout']
        self.wait_for_subscribers = values['wait_for_subscribers']
        duration = values['duration']
        self.last_step = max(1, round(duration / self.dt)) if duration else None
        self.progress_every = max(1, round(PROGRESS_PERIOD / self.dt))
        self.pose_noise_std = values['pose_noise_std']
        self.pose_frame_id = values['pose_frame_id']
        self.rng = np.random.default_rng(values['noise_seed'])
        self.poses = deque(maxlen=values['pose_latency_steps'] + 1)
        try:
            if values['urdf_path']:
                self.arm = PyBulletArm(urdf_file(values['urdf_path']), values['tip_link'],
                                       values['tool_offset'], [0.0, 0.0, -values['gravity']],
                                       plant, q0, qdot0, self.dt, values['gui'])
            else:
                self.arm = PyBulletArm.planar(plant, values['joint_names'], q0, qdot0, self.dt,
                                              values['gui'])
        except pybullet.error as err:
            raise ConfigError('urdf_path', f"cannot load '{values['urdf_path']}': {err}") from err
        except ValueError as err:
            name, _, reason = str(err).partition(': ')
            raise ConfigError(name, reason) from err
        self.joint_names = self.arm.joint_names
        self.camera_rotation = rpy_matrix(values['camera_rpy'])
        self.finished = Future()

        n = self.arm.n
        self.k = 0
        self.effort = np.zeros(n)       # applied during the step that led to state k
        self.command = np.zeros(n)
        self.command_time = -np.inf     # monotonic time of the newest valid command
        self.published_at = time.monotonic()
        self.started = self.mode == 'realtime'
        self.lockstep_timeouts = 0      # steps taken without an answer
        self.progress_mark = (0, time.monotonic())

        # One message object per topic, refilled every step.
        self.clock_msg, self.pose_msg, self.state_msg = Clock(), PoseStamped(), JointState()
        self.pose_msg.header.frame_id = self.pose_frame_id
        self.state_msg.name = self.joint_names
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, topics.PUBLISH_QOS)
        self.pose_pub = self.create_publisher(PoseStamped, topics.POSE, topics.PUBLISH_QOS)
        self.state_pub = self.create_publisher(JointState, topics.JOINT_STATES, topics.PUBLISH_QOS)
        topics.subscribe_decoded(self, Float64MultiArray, topics.COMMANDS, self.on_command,
                                 topics.SENSOR_QOS)
        self.anchor = None              # realtime: wall time of state 0, set on the first tick
        if self.mode == 'realtime':
            self.timer = self.create_timer(self.dt, self.on_realtime_tick)
        else:
            self.timer = self.create_timer(min(WAIT_PERIOD, self.lockstep_timeout),
                                           self.on_lockstep_tick)
        self.get_logger().info(
            f'mode {self.mode}, dt {self.dt} s, joints {self.joint_names}, friction '
            f"'{plant.friction_model}', pose every {self.pose_every} steps")
        if self.mode == 'lockstep':
            self.get_logger().info(f'waiting for a controller (and {self.wait_for_subscribers} '
                                   f'subscriber(s) of {topics.JOINT_STATES})')
        self.measure()
        self.publish()

    def on_command(self, msg):
        """Keep the newest valid command; in lockstep it answers the last state: step."""
        # math.isfinite over the values: a NumPy call costs more at this size.
        if len(msg.data) != len(self.effort) or not all(map(math.isfinite, msg.data)):
            self.get_logger().warn(f'ignoring a command of {len(msg.data)} values (need '
                                   f'{len(self.effort)} finite ones)', throttle_duration_sec=2.0)
            return
        command = np.array(msg.data, dtype=float)     # a copy: rosbags may share its buffer
        self.command, self.command_time = command, time.monotonic()
        if self.mode == 'lockstep' and not self.finished.done():
            if not self.started:
                if self.state_pub.get_subscription_count() < self.wait_for_subscribers:
                    return
                self.started = True
                self.progress_mark = (self.k, time.monotonic())
                self.get_logger().info('controller answered; simulated time starts')
            self.advance(command)

    def on_lockstep_tick(self):
        """Re-publish state 0 until a controller answers; time out a missing answer."""
        if self.finished.done():
            return
        if not self.started:
            self.publish()
        elif time.monotonic() - self.published_at > self.lockstep_timeout:
            self.lockstep_timeouts += 1
            self.get_logger().warn(f'no command within lockstep_timeout '
                                   f'({self.lockstep_timeout} s); stepping on the watchdog',
                                   throttle_duration_sec=2.0)
            self.advance(self.watchdog_effort())

    def on_realtime_tick(self):
        """Run the steps due by now (step k is due at anchor + k dt)."""
        if self.anchor is None:
            self.anchor = time.monotonic() - self.dt
        behind = int((time.monotonic() - self.anchor) / self.dt) - self.k
        if behind > MAX_LAG_STEPS:
            self.get_logger().warn(f'{behind} steps behind real time; re-anchoring',
                                   throttle_duration_sec=2.0)
            self.anchor += (behind - 1) * self.dt
            behind = 1
        for _ in range(behind):
            if self.finished.done():
                return
            self.advance(self.watchdog_effort())

    def watchdog_effort(self):
        """Return the newest command, or zero once it is older than command_timeout."""
        if time.monotonic() - self.command_time > self.command_timeout:
            return np.zeros_like(self.effort)
        return self.command

    def advance(self, effort):
        """Apply ``effort`` for one step, then measure and publish the new state."""
        self.arm.step(effort)
        self.k += 1
        self.effort = effort
        self.measure()
        self.publish()
        if self.k - self.progress_mark[0] >= self.progress_every:
            wall = time.monotonic() - self.progress_mark[1]
            factor = (self.k - self.progress_mark[0]) * self.dt / wall
            self.get_logger().info(f't = {self.k * self.dt:.1f} s, real-time factor {factor:.2f}')
            self.progress_mark = (self.k, time.monotonic())
        if self.k == self.last_step:
            self.get_logger().info(f'duration reached at t = {self.k * self.dt:.3f} s')
            self.timer.cancel()
            self.finished.set_result(True)

    def measure(self):
        """Record the (noisy) tip position of state k for the delayed pose."""
        noise = self.rng.normal(0.0, self.pose_noise_std, 3)
        position = self.camera_rotation @ self.arm.end_effector_position()
        self.poses.append((self.k, position + noise))

    def publish(self):
        """Publish the pose (on its steps), the joint state of step k, then /clock."""
        now = stamp(round(self.k * self.dt * 1e9))
        if self.k % self.pose_every == 0:
            measured_k, (x, y, z) = self.poses[0]  # pose_latency_steps ago (or state 0)
            self.pose_msg.header.stamp = stamp(round(measured_k * self.dt * 1e9))
            position = self.pose_msg.pose.position
            position.x, position.y, position.z = x, y, z
            self.pose_pub.publish(self.pose_msg)
        q, qdot = self.arm.state()
        self.state_msg.header.stamp = now
        self.state_msg.position, self.state_msg.velocity = q.tolist(), qdot.tolist()
        self.state_msg.effort = self.effort.tolist()
        self.state_pub.publish(self.state_msg)
        self.published_at = time.monotonic()
        # Last: no node here waits on /clock, and the controller waits on the state.
        self.clock_msg.clock = now
        self.clock_pub.publish(self.clock_msg)

    def destroy_node(self):
        """Close the PyBullet client, then destroy the node."""
        self.arm.close()
        super().destroy_node()


def main(args=None):
    """Run the plant until its duration is reached or it is signalled; return the exit code."""
    return spin_node(SimNode, PLANT_NODE, args)


if __name__ == '__main__':
    sys.exit(main())
