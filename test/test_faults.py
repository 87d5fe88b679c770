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
Process faults with real processes: the controller killed (SIGKILL) and restarted.

The plant's watchdog must zero the effort within command_timeout, and the new
controller must start from the estimates the old one saved.  The measured
times are printed for the README's fault table.
"""

import json
import signal
import threading
import time

from adaptive_regulator import topics
from conftest import wait_for
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

PARAMS = 'config/paper_two_link.yaml'
COMMAND_TIMEOUT = 0.05


@pytest.mark.dds
def test_controller_killed_then_restarted(processes, tmp_path, ros_env):
    estimates = tmp_path / 'estimates.json'
    controller_args = ('-m', 'adaptive_regulator.controller_node', '--ros-args',
                       '--params-file', PARAMS, '-p', f'estimates_file:={estimates}',
                       '-p', 'save_period:=0.2')
    processes.python('-m', 'sim_bridge.sim_node', '--ros-args', '--params-file', PARAMS,
                     '-p', 'mode:=realtime', '-p', f'command_timeout:={COMMAND_TIMEOUT}')
    controller = processes.python(*controller_args)

    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('observer', context=context)
    efforts = []                                   # (wall time, applied effort)
    node.create_subscription(JointState, topics.JOINT_STATES,
                             lambda m: efforts.append((time.monotonic(), np.array(m.effort))),
                             topics.SENSOR_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        def effort_since(start, active):
            return next((t for t, e in list(efforts) if t > start and np.any(e != 0) == active),
                        None)

        wait_for(lambda: effort_since(0, True), 60, what='the loop to close')
        wait_for(lambda: estimates.exists(), 30, what='a periodic save')
        killed = time.monotonic()
        processes.stop(controller, signal.SIGKILL)
        safe = wait_for(lambda: effort_since(killed, False), 10, what='zero effort')
        assert safe - killed <= COMMAND_TIMEOUT + 0.1   # watchdog + one DDS hop, generous
        saved = json.loads(estimates.read_text())       # whole, despite the kill
        restarted = time.monotonic()
        second = processes.python(*controller_args)
        said = []
        threading.Thread(target=lambda: said.extend(second.stdout), daemon=True).start()
        recovered = wait_for(lambda: effort_since(restarted, True), 60, what='control again')
        wait_for(lambda: any(f"phi_j_hat {saved['phi_j_hat']}" in line for line in said), 10,
                 what='the saved estimates to be loaded')
        print(f'\ncontroller SIGKILL: zero effort after {(safe - killed) * 1e3:.1f} ms; '
              f'control again {recovered - restarted:.2f} s after the restart')
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
