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

"""The controller as a managed node over DDS: every transition, the safe hold, kept estimates."""

import json
import subprocess
import sys
import time

from adaptive_regulator.tools.commands import lifecycle
from conftest import wait_for
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

PARAMS = 'config/paper_two_link.yaml'
pytestmark = pytest.mark.dds


class Probe:
    """Feeds the controller joint states and poses, and keeps what it answers."""

    def __init__(self):
        self.node = rclpy.create_node('probe')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.cmd, self.state = [], []
        self.node.create_subscription(Float64MultiArray, '/effort_controller/commands',
                                      lambda m: self.cmd.append(np.array(m.data)), 100)
        self.node.create_subscription(Float64MultiArray, '/regulator/state',
                                      lambda m: self.state.append(self._split(m)), 100)
        self.js = self.node.create_publisher(JointState, '/joint_states', 10)
        self.pose = self.node.create_publisher(PoseStamped, '/end_effector/pose', 10)
        self.k = 0

    @staticmethod
    def _split(msg):
        labels = msg.layout.dim[0].label.split(',')
        record = dict(zip(labels, msg.data))
        return np.array([v for name, v in record.items() if name.startswith('phi_')])

    def spin_until(self, predicate, timeout=20.0, what='condition'):
        return wait_for(lambda: self.executor.spin_once(timeout_sec=0.01) or predicate(),
                        timeout, what=what)

    def feed(self):
        """Publish the pose and joint state of the next 1 ms step (an arm at rest)."""
        self.k += 1
        t = 1.0 + 1e-3 * self.k
        stamp = (int(t), int(round((t % 1) * 1e9)))
        pose = PoseStamped()
        pose.header.frame_id = 'world'
        pose.header.stamp.sec, pose.header.stamp.nanosec = stamp
        pose.pose.position.x, pose.pose.position.y = 1.4, 1.2     # away from x_d: e != 0
        self.pose.publish(pose)
        js = JointState(name=['joint1', 'joint2'], position=[0.5, -0.5], velocity=[0.1, 0.2])
        js.header.stamp.sec, js.header.stamp.nanosec = stamp
        self.js.publish(js)

    def step(self):
        """Feed one step and wait for its command and state record; return the command."""
        count, records = len(self.cmd), len(self.state)
        self.feed()
        self.spin_until(lambda: len(self.cmd) > count and len(self.state) > records,
                        what='a command and its state record')
        return self.cmd[-1]

    def quiet(self, steps=5, seconds=0.5):
        """Feed ``steps`` steps over ``seconds`` of spinning; return the commands that came."""
        count = len(self.cmd)
        for _ in range(steps):
            self.feed()
            end = time.monotonic() + seconds / steps
            while time.monotonic() < end:
                self.executor.spin_once(timeout_sec=0.01)
        return self.cmd[count:]

    def lifecycle(self, command, transition=None):
        """Run the lifecycle command's logic against /regulator from this node."""
        return lifecycle.run(self.node, self.executor, '/regulator', command, transition)

    def set_parameter(self, name, value):
        client = self.node.create_client(SetParameters, '/regulator/set_parameters')
        assert client.wait_for_service(timeout_sec=20)
        future = client.call_async(SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg()]))
        self.executor.spin_until_future_complete(future, timeout_sec=20)
        return future.result().results[0]


@pytest.fixture
def probe(ros_env):
    rclpy.init()
    probe = Probe()
    yield probe
    probe.node.destroy_node()
    rclpy.try_shutdown()


def test_every_transition_with_the_safe_hold_and_kept_estimates(processes, probe, tmp_path):
    saved = tmp_path / 'estimates.json'
    # Started unconfigured, with limits the a-priori bound ([434.7, 146.2] N m) exceeds.
    ctrl = processes.python('-m', 'adaptive_regulator.nodes.regulator_node', '--ros-args',
                            '--params-file', PARAMS, '-p', 'autostart:=false',
                            '-p', 'effort_limits:=[10.0, 10.0]', '-p', f'estimates_file:={saved}',
                            '-p', 'state_rate:=0.0')   # a ~/state record for every step
    probe.spin_until(lambda: probe.js.get_subscription_count()
                     and probe.pose.get_subscription_count(), what='the controller to subscribe')
    assert probe.lifecycle('get') == (0, 'unconfigured [1]')
    assert probe.quiet() == []                           # unconfigured: no command
    assert probe.lifecycle('set', 'activate')[0] == 2    # not available yet
    # A refused configure leaves it unconfigured (the reason is in its log).
    assert probe.lifecycle('set', 'configure')[0] == 1
    assert probe.lifecycle('get') == (0, 'unconfigured [1]')
    assert probe.set_parameter('effort_limits', [500.0, 200.0]).successful
    assert probe.lifecycle('set', 'configure') == (0, 'configure: done, now inactive [2]')
    code, listing = probe.lifecycle('list')
    assert code == 0 and 'activate' in listing and 'cleanup' in listing
    assert probe.quiet() == []                           # inactive: no command

    assert probe.lifecycle('set', 'activate')[1] == 'activate: done, now active [3]'
    for _ in range(20):
        assert np.any(probe.step() != 0)
    learned = probe.state[-1]
    assert np.any(learned != probe.state[0])             # the estimates moved
    records = len(probe.state)

    commands = len(probe.cmd)
    assert probe.lifecycle('set', 'deactivate')[0] == 0
    probe.spin_until(lambda: len(probe.cmd) > commands, what='the safe command')
    assert probe.quiet(steps=10, seconds=1.0) == []      # then nothing
    assert len(probe.cmd) == commands + 1 and not np.any(probe.cmd[-1])
    assert len(probe.state) == records

    assert probe.lifecycle('set', 'activate')[0] == 0
    probe.step()
    # The first update after activation adapts over dt = 0: exactly the kept estimates.
    np.testing.assert_array_equal(probe.state[records], learned)
    for _ in range(5):
        probe.step()
    last = probe.state[-1]

    assert probe.lifecycle('set', 'deactivate')[0] == 0
    assert probe.lifecycle('set', 'cleanup') == (0, 'cleanup: done, now unconfigured [1]')
    kept = json.loads(saved.read_text())
    np.testing.assert_array_equal(np.concatenate([kept['phi_hat'], kept['phi_j_hat']]), last)
    saved.unlink()
    assert probe.lifecycle('set', 'configure')[0] == 0       # loads nothing: file removed
    assert probe.lifecycle('set', 'shutdown') == (0, 'shutdown: done, now finalized [4]')
    assert saved.exists()                                    # saved again at shutdown
    assert probe.lifecycle('list') == (0, '')
    assert processes.stop(ctrl) == 0
    log = ctrl.stdout.read()
    assert 'configure refused: effort_limits:' in log, log


def test_the_command_line_tool(processes, ros_env):
    processes.python('-m', 'adaptive_regulator.nodes.regulator_node', '--ros-args',
                     '--params-file', PARAMS, '-p', 'autostart:=false')
    tool = [sys.executable, '-m', 'adaptive_regulator.tools.commands.lifecycle', '/regulator']
    run = subprocess.run(tool + ['set', 'configure'], capture_output=True, text=True,
                         timeout=60, env=ros_env)
    assert (run.returncode, run.stdout.strip()) == (0, 'configure: done, now inactive [2]')
    run = subprocess.run(tool + ['set', 'configure'], capture_output=True, text=True,
                         timeout=60, env=ros_env)
    assert run.returncode == 2 and "'configure' is not available now" in run.stderr
    run = subprocess.run(tool + ['get'], capture_output=True, text=True, timeout=60,
                         env=ros_env)
    assert (run.returncode, run.stdout.strip()) == (0, 'inactive [2]')
