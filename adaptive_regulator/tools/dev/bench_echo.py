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
The bench's echo peer: the middleware's floor, started as its own process.

    python -m adaptive_regulator.tools.dev.bench_echo --ros-args ...

A module of its own so that the peer imports what the controller imports and
no more (the bench module's numba and PyBullet took 0.5 s more to import).
"""

import sys

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ...nodes import cdr, topics
from ...nodes.spin import spin_node


class EchoNode(Node):
    """
    Answer every joint state with a command of the same length.

    It receives and answers as the controller does: a raw subscription that keeps the
    newest state, read by the controller's CDR reader, and a serialized command that names
    the state it answers.
    """

    def __init__(self, **kwargs):
        super().__init__('echo', **kwargs)
        self._pub = self.create_publisher(Float64MultiArray, topics.COMMANDS, topics.PUBLISH_QOS)
        topics.subscribe_decoded(self, JointState, topics.JOINT_STATES, self._on_state,
                                 topics.NEWEST_QOS, cdr.JointStateReader())

    def _on_state(self, msg):
        label = topics.ANSWERS + str(topics.stamp_ns(msg))
        self._pub.publish(topics.float64_array_cdr(np.zeros(len(msg.position)), label))


def main():
    """Spin the echo until SIGINT or SIGTERM; return the exit code."""
    return spin_node(EchoNode, 'echo', sys.argv)


if __name__ == '__main__':
    sys.exit(main())
