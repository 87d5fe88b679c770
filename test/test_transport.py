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

"""The UDP profile of the tests and tools: no shared memory, localhost discovery; kill_ab."""

import os
import sys

from adaptive_regulator.tools.dev import kill_ab
from adaptive_regulator.tools.lib.processes import private_env
from conftest import wait_for
import pytest

TALKER = """
import sys, time, rclpy
from std_msgs.msg import String
from adaptive_regulator.nodes.spin import use_profiles
use_profiles()
rclpy.init()
node = rclpy.create_node('talker')
pub = node.create_publisher(String, 'chatter', 10)
print('ready', flush=True)
while True:
    pub.publish(String(data='x'))
    rclpy.spin_once(node, timeout_sec=0.05)
"""


def shared_memory_maps(pid):
    """Return how many of the process's mappings are Fast DDS shared-memory files."""
    with open(f'/proc/{pid}/maps', encoding='utf-8') as maps:
        return sum('/dev/shm/fastrtps' in line for line in maps)


@pytest.mark.dds
@pytest.mark.parametrize('transport, shared', [('udp', False), ('shm+udp', True)])
def test_the_udp_profile_maps_no_shared_memory_and_still_talks(processes, transport, shared):
    domain = int(processes.env['ROS_DOMAIN_ID'])
    talker = processes.start([sys.executable, '-c', TALKER], env=private_env(domain, transport))
    assert talker.stdout.readline().strip() == 'ready'
    import rclpy
    from rclpy.context import Context
    from std_msgs.msg import String
    context = Context()
    rclpy.init(context=context)         # this process: UDPv4 on 127.0.0.1 (conftest)
    try:
        node = rclpy.create_node('listener', context=context)
        got = []
        node.create_subscription(String, 'chatter', got.append, 10)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        wait_for(lambda: executor.spin_once(timeout_sec=0.05) or got, 30, what='a message')
        assert (shared_memory_maps(talker.pid) > 0) == shared
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


@pytest.mark.dds
def test_kill_ab_runs_a_block_of_each_transport(capsys, monkeypatch):
    monkeypatch.delenv('ROS_DOMAIN_ID', raising=False)
    assert kill_ab.main(['--blocks', '1', '--kills', '1']) == 0
    out = capsys.readouterr().out
    for transport in ('shm+udp', 'udp'):
        assert f'block 1/1 {transport}: 1 kills in' in out
        assert f'| {transport} | 1 | ' in out
    assert os.path.exists(out.split('per kill: ')[1].split()[0])
