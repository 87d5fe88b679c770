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
The lockstep pairing cannot slip, whatever the start-up timing (stress: `make stress`).

Starts plant and controller STARTS times (default 30), each after a random delay, and
checks with answer_lags that every state was answered by the command naming it.  Too
long for `make test` (about 4 s a start); `make stress` runs it.
"""

import os
import random
import time

from adaptive_regulator.nodes import topics
from adaptive_regulator.tools.lib.bag_trace import answer_lags
from conftest import wait_for
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

PARAMS = 'config/paper_two_link.yaml'
STARTS = int(os.environ.get('STARTS', '30'))
STEPS = 200


@pytest.mark.stress
def test_lockstep_answers_every_state_with_its_own_command(processes):
    rng = random.Random(7)
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    node = rclpy.create_node('pairing_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    states, commands = [], []
    command_sub = node.create_subscription(Float64MultiArray, topics.COMMANDS, commands.append,
                                           topics.PUBLISH_QOS)
    probe = {}

    def spin():
        # The probe subscribes to the states only once its command reader has matched the
        # controller, so the plant (waiting for 2 subscribers) cannot start before it does.
        if not probe and command_sub.get_publisher_count():       # matched, not just seen
            probe['states'] = node.create_subscription(JointState, topics.JOINT_STATES,
                                                       states.append, topics.PUBLISH_QOS)
        executor.spin_once(timeout_sec=0.01)

    try:
        for start in range(STARTS):
            states.clear()
            commands.clear()
            order = [('sim', 'sim_bridge.sim_node', ['-p', 'mode:=lockstep', '-p',
                      f'duration:={STEPS / 1000}', '-p', 'wait_for_subscribers:=2']),
                     ('controller', 'adaptive_regulator.nodes.regulator_node', [])]
            rng.shuffle(order)
            procs = {}
            for name, module, extra in order:
                end = time.monotonic() + rng.uniform(0.0, 1.0)
                while time.monotonic() < end:
                    spin()
                procs[name] = processes.python('-m', module, '--ros-args', '--params-file',
                                               PARAMS, *extra)
            wait_for(lambda: spin() or procs['sim'].poll() is not None, 60, interval=0.0,
                     what=f'start {start}: the plant to finish')
            assert procs['sim'].returncode == 0, procs['sim'].stdout.read()
            end = time.monotonic() + 0.3
            while time.monotonic() < end:
                spin()
            processes.stop(procs['controller'])
            node.destroy_subscription(probe.pop('states'))
            wait_for(lambda: spin() or not node.count_publishers(topics.COMMANDS), 10,
                     interval=0.0, what='the controller to leave the graph')
            unique = {topics.stamp_ns(m.header.stamp): m for m in states}
            stamps = sorted(unique)
            lags = answer_lags(stamps, [tuple(unique[s].effort) for s in stamps],
                               [(tuple(m.data), topics.answered_stamp(m)) for m in commands])
            # Every state from state 0 on: time starts once the probe acknowledged state 0.
            assert stamps == [k * 10**6 for k in range(STEPS + 1)], start
            # A slip would show in every state from the start on.
            assert lags.size >= len(stamps) - 10 and not lags.any(), \
                f'start {start}: lags {sorted(set(lags.tolist()))}'
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
