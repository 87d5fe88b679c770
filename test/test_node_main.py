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

"""spin_node at exit: reliable readers get every sample, even from a writer that quits at once."""

import time

from conftest import wait_for
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

BURST = 4000    # below the 5000 samples Fast DDS keeps in a reader by default

# A node that publishes BURST reliable messages as soon as a reader is matched, then is done.
PUBLISHER = f"""
import sys, time
from adaptive_regulator.nodes import topics
from adaptive_regulator.nodes.spin import spin_node
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray


class Burst(Node):
    def __init__(self):
        super().__init__('burst')
        pub = self.create_publisher(Float64MultiArray, '/burst', topics.PUBLISH_QOS)
        while pub.get_subscription_count() < 1:
            time.sleep(0.01)
        for i in range({BURST}):
            pub.publish(Float64MultiArray(data=[float(i)] * 100))
        self.finished = Future()
        self.finished.set_result(True)


sys.exit(spin_node(Burst, 'burst'))
"""


@pytest.fixture
def ros(ros_env):
    rclpy.init()
    yield
    rclpy.try_shutdown()


def test_a_writer_that_quits_at_once_still_delivers_every_sample(ros, processes):
    node = rclpy.create_node('reader')
    got = []
    qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE,
                     history=HistoryPolicy.KEEP_LAST)
    node.create_subscription(Float64MultiArray, '/burst', lambda m: got.append(m.data[0]), qos)
    writer = processes.python('-c', PUBLISHER)
    # The reader takes nothing while the burst goes out, as a recorder that lags.
    wait_for(lambda: writer.poll() is not None, 60.0, what='the writer to exit')
    assert writer.returncode == 0, writer.stdout.read()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    end = time.monotonic() + 3.0
    while time.monotonic() < end and len(got) < BURST:
        executor.spin_once(timeout_sec=0.05)
    assert got == [float(i) for i in range(BURST)]
    node.destroy_node()
