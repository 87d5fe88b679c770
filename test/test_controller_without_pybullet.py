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

"""The deployed controller needs no PyBullet: it starts, activates and regulates without it."""

import sys

from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.core.regulator import control, Estimates
from adaptive_regulator.nodes import topics
from adaptive_regulator.params.build import urdf_file
from adaptive_regulator.tools.commands import lifecycle
from adaptive_regulator.tools.lib.scenario import load_scenario
from conftest import wait_for
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

PARAMS = 'config/paper_two_link.yaml'
BLOCKED = ('pybullet', 'pybullet_data')
pytestmark = pytest.mark.dds

# The `controller` entry point, in a process where any import of PyBullet raises ImportError.
CONTROLLER = '\n'.join([
    'import sys',
    f'for name in {BLOCKED}:',
    '    sys.modules[name] = None',
    'from adaptive_regulator.nodes.regulator_node import main',
    f"sys.exit(main(['controller', '--ros-args', '--params-file', '{PARAMS}']))",
])


@pytest.fixture
def probe(ros_env):
    rclpy.init()
    node = rclpy.create_node('probe')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()


def test_controller_comes_up_active_and_commands_the_law_without_pybullet(processes, probe):
    node, executor = probe
    controller = processes.python('-c', CONTROLLER)
    code, state = lifecycle.run(node, executor, '/regulator', 'get')
    assert (code, state) == (0, 'active [3]'), \
        f'{state}\n{controller.stdout.read() if controller.poll() is not None else ""}'

    records = []
    node.create_subscription(Float64MultiArray, '/regulator/state', records.append, 10)
    js = node.create_publisher(JointState, '/joint_states', 10)
    pose = node.create_publisher(PoseStamped, '/end_effector/pose', 10)
    q, qdot, x = np.array([0.5, -0.5]), np.array([0.3, -0.2]), np.array([2.39, 0.86])
    steps = []

    def fed_until_a_record():
        """Publish the pose and joint state of the next 1 ms step; return the records."""
        steps.append(len(steps) + 1)
        stamp = divmod(1000 + steps[-1], 1000)      # t = 1.001, 1.002, ... s
        pose_msg = PoseStamped()
        pose_msg.header.frame_id = 'world'
        pose_msg.header.stamp.sec, pose_msg.header.stamp.nanosec = stamp[0], stamp[1] * 10**6
        pose_msg.pose.position.x, pose_msg.pose.position.y = x
        state = JointState(name=['joint1', 'joint2'], position=list(q), velocity=list(qdot))
        state.header.stamp = pose_msg.header.stamp
        pose.publish(pose_msg)
        js.publish(state)
        executor.spin_once(timeout_sec=0.05)
        return records
    wait_for(fed_until_a_record, 30.0, what='a ~/state record: the law acted')
    record = topics.split_state(records[0].layout.dim[0].label.split(','), records[0].data)
    # The command of eq. (11) with the estimates the record carries (those after the step).
    config = load_scenario(PARAMS).config
    est = Estimates(np.array(record['phi_hat']), np.array(record['phi_j_hat']))
    tau, e = control(config, est, q, qdot, x)
    np.testing.assert_allclose(record['tau'], tau, rtol=1e-12)
    np.testing.assert_allclose(record['e'], e, rtol=1e-12)
    assert controller.poll() is None
    assert processes.stop(controller) == 0


def test_a_pybullet_data_path_without_pybullet_names_the_fix(monkeypatch):
    monkeypatch.setitem(sys.modules, 'pybullet_data', None)
    assert urdf_file('/arms/arm.urdf') == '/arms/arm.urdf'      # other paths need nothing
    with pytest.raises(ConfigError, match='^urdf_path:.*pip install pybullet'):
        urdf_file('pybullet_data/kuka_iiwa/model.urdf')
