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
Process faults with real processes: the controller or the plant killed (SIGKILL), restarted.

A dead controller: the plant's watchdog must zero the effort within
command_timeout, and the new controller must start from the estimates the old
one saved.  That is judged on the plant's clock: from the stamp of the state
that the dead controller's last command answers to the stamp of the first
zero-effort state, not by when the states arrive (the plant's publish can block
for seconds after the kill, stepping nothing: docs/nodes.md, "A publish that
blocks"; and a loaded observer lags).
A dead plant: the controller must treat the new plant's clock as a
discontinuity, then control again with its estimates.  The measured times
are printed (pytest -s) for the fault table of docs/safety.md.
"""

import json
import signal
import threading
import time

from adaptive_regulator.nodes import topics
from conftest import wait_for
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

PARAMS = 'config/paper_two_link.yaml'
COMMAND_TIMEOUT = 0.05


@pytest.mark.dds
def test_controller_killed_then_restarted(processes, tmp_path, ros_env):
    estimates = tmp_path / 'estimates.json'
    controller_args = ('-m', 'adaptive_regulator.nodes.regulator_node', '--ros-args',
                       '--params-file', PARAMS, '-p', f'estimates_file:={estimates}',
                       '-p', 'save_period:=0.2')
    processes.python('-m', 'sim_bridge.sim_node', '--ros-args', '--params-file', PARAMS,
                     '-p', 'mode:=realtime', '-p', f'command_timeout:={COMMAND_TIMEOUT}')
    controller = processes.python(*controller_args)

    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('observer', context=context)
    efforts = []                                   # (wall time, applied effort, stamp [s])
    # Deep: a loaded observer falls behind, and should then get every state late rather
    # than skip the first zero-effort one (5000, Fast DDS's cap without nodes/spin.py's
    # profiles).
    node.create_subscription(JointState, topics.JOINT_STATES,
                             lambda m: efforts.append((time.monotonic(), np.array(m.effort),
                                                       topics.stamp_ns(m.header.stamp) * 1e-9)),
                             QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT))
    answered = []                                  # the stamps [s] the commands answer
    node.create_subscription(Float64MultiArray, topics.COMMANDS,
                             lambda m: answered.append(topics.answered_stamp(m) * 1e-9), 1000)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        def effort_since(start, active, clock=0):
            """Return when (clock 0: arrival, 2: stamp) a state with(out) effort came after."""
            return next((sample[clock] for sample in list(efforts)
                         if sample[clock] > start and np.any(sample[1] != 0) == active), None)

        wait_for(lambda: effort_since(0, True), 60, what='the loop to close')
        wait_for(lambda: estimates.exists() and answered, 30, what='a save and a command')
        killed = time.monotonic()
        processes.stop(controller, signal.SIGKILL)
        arrived = wait_for(lambda: effort_since(killed, False), 10, what='zero effort')

        def drained():                    # every command still queued here handled
            count = len(answered)
            time.sleep(1.0)
            return len(answered) == count

        wait_for(drained, 30, what="the dead controller's commands")
        last = answered[-1]
        safe = wait_for(lambda: effort_since(last, False, clock=2), 10, what='zero effort')
        assert safe - last <= COMMAND_TIMEOUT + 0.1     # watchdog + one DDS hop, generous
        saved = json.loads(estimates.read_text())       # whole, despite the kill
        restarted = time.monotonic()
        second = processes.python(*controller_args)
        said = []
        threading.Thread(target=lambda: said.extend(second.stdout), daemon=True).start()
        try:
            recovered = wait_for(lambda: effort_since(restarted, True), 60, what='control again')
        except pytest.fail.Exception as err:
            since = [sample for sample in list(efforts) if sample[0] > restarted]
            pytest.fail(f'{err}; {len(since)} states since the restart (the last at stamp '
                        f'{since[-1][2] if since else None} s); the restarted controller '
                        'said:\n' + ''.join(said[-20:]))
        wait_for(lambda: any(f"phi_j_hat {saved['phi_j_hat']}" in line for line in said), 10,
                 what='the saved estimates to be loaded')
        print(f'\ncontroller SIGKILL: zero effort {(safe - last) * 1e3:.1f} ms of plant time '
              f'after the state the last command answers, seen {(arrived - killed) * 1e3:.1f} '
              'ms after the kill; '
              f'control again {recovered - restarted:.2f} s after the restart')
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


@pytest.mark.dds
def test_plant_killed_then_restarted(processes, ros_env):
    """A restarted plant: the controller goes safe, then controls again with its estimates."""
    sim_args = ('-m', 'sim_bridge.sim_node', '--ros-args', '--params-file', PARAMS,
                '-p', 'mode:=realtime')
    sim = processes.python(*sim_args)
    controller = processes.python('-m', 'adaptive_regulator.nodes.regulator_node', '--ros-args',
                                  '--params-file', PARAMS, '-p', 'state_rate:=0.0')
    said = []
    threading.Thread(target=lambda: said.extend(controller.stdout), daemon=True).start()
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('observer', context=context)
    records = []                                   # (wall time, ~/state record)
    node.create_subscription(Float64MultiArray, '/regulator/state',
                             lambda m: records.append((time.monotonic(), list(m.data))), 1000)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    try:
        wait_for(lambda: len(records) > 500, 60, what='the loop to run')
        processes.stop(sim, signal.SIGKILL)
        wait_for(lambda: time.monotonic() - records[-1][0] > 0.5, 10, what='updates to stop')
        before = records[-1][1]
        restarted = time.monotonic()
        processes.python(*sim_args)
        wait_for(lambda: records[-1][0] > restarted, 60, what='control again')
        resumed, after = next((t, r) for t, r in records if t > restarted)
        # The new plant's clock restarts at 0; by the time discovery is done it may be
        # behind or ahead of the old one: either way a stamp discontinuity, hence safe.
        wait_for(lambda: any('went back' in line or 'jumped forward' in line for line in said),
                 10, what='the reason: ' + ''.join(said[-5:]))
        # The estimates carried over (moved by at most a step or two of adaptation).
        np.testing.assert_allclose(after[3:7], before[3:7], atol=1e-3)
        print(f'\nplant SIGKILL: control again {resumed - restarted:.2f} s after the restart')
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
