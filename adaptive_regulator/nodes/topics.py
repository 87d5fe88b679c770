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
Topic names, QoS profiles and the layout of ~/state, shared by every node.

~/state (std_msgs/Float64MultiArray) is one flat record per control update:

    data = [t, e_1..e_m, phi_hat_1..phi_hat_p, phi_j_hat_1..phi_j_hat_p2,
            tau_bound_1..tau_bound_n, tau_1..tau_n]

t is the stamp of the joint state answered [s].  layout.dim[0].label holds
the comma-separated component names, so a reader needs no other schema.
"""

import struct

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.serde import SerdeError
from rosbags.typesys import get_typestore, Stores

JOINT_STATES = '/joint_states'
POSE = '/end_effector/pose'
COMMANDS = '/effort_controller/commands'
CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'
STATE = '/regulator/state'   # the controller's ~/state under its default name
MARKERS = '/regulator/markers'      # the controller's ~/markers: what it believes
PLANT_MARKERS = '/sim/markers'      # the plant's ~/markers: the true arm
ROBOT_DESCRIPTION = '/robot_description'
# The 1 kHz topics again at monitor_rate, for live views (Monitor): a reader of the
# loop's own topics costs the loop each sample's delivery (docs/live_view.md).
MONITOR = '/monitor'
MONITORED = (JOINT_STATES, POSE, COMMANDS, STATE)

# Publishers are reliable (ros2_control's forward_command_controller and rosbag2
# subscribe reliably); subscribers are best-effort, which matches both kinds.
# Deep history: a reliable reader (recorder, ros2 bag) that stalls up to ~10 s at 1 kHz gets
# the samples re-sent instead of losing them; best-effort readers are unaffected.
PUBLISH_QOS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)
SENSOR_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                        history=HistoryPolicy.KEEP_LAST)
# The controller's inputs: only the newest sample is kept, so that a controller that fell
# behind answers the newest state instead of working through a backlog (docs/nodes.md).
NEWEST_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                        history=HistoryPolicy.KEEP_LAST)
MONITOR_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                         history=HistoryPolicy.KEEP_LAST)
# What robot_state_publisher expects of /robot_description: the last text, kept for late joiners.
DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             history=HistoryPolicy.KEEP_LAST,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)

# The CDR codec of the Jazzy message types (rosbags): the recorder writes bags with it, and
# the nodes decode their raw subscriptions with it.  It builds a message several times
# faster than rclpy builds its own message objects (PoseStamped 3.8 against 17.8 us).
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

# A command names the joint state it answers in layout.dim[0].label, as 'answers_ns=<stamp>'
# (Float64MultiArray has no header; ros2_control's forward_command_controller ignores the
# layout).  The plant pairs a command with the state it answers by this stamp, and a
# command without it by arrival order (docs/nodes.md, "Modes").
ANSWERS = 'answers_ns='


def stamp_ns(stamp):
    """Return a builtin_interfaces/Time (or anything with sec, nanosec) in integer ns."""
    return stamp.sec * 10**9 + stamp.nanosec


def monitor_topic(topic):
    """Return the name of ``topic``'s copy at monitor_rate: '/monitor/joint_states'."""
    return MONITOR + topic


class Monitor:
    """
    A 1 kHz topic's copy on monitor_topic(): the first sample of each 1/rate s of stamps.

    Best-effort and depth 1: a live view needs the newest sample, never a backlog.
    A loop with no view pays the check of each stamp and a publish to no reader per
    period, about 0.3 % of a lockstep step (docs/nodes.md#monitor).
    """

    def __init__(self, node, msg_type, topic, rate):
        """Publish on monitor_topic(``topic``) at ``rate`` [Hz of stamps]; 0: not at all."""
        self.period_ns = round(1e9 / rate) if rate > 0 else 0
        self.publisher = node.create_publisher(msg_type, monitor_topic(topic), MONITOR_QOS) \
            if rate > 0 else None
        self.slot = None

    def due(self, ns):
        """Whether the sample stamped ``ns`` [ns] opens a new period; if so, it is taken."""
        if self.publisher is None:
            return False
        slot = ns // self.period_ns     # a stamp that went back opens one too
        if slot == self.slot:
            return False
        self.slot = slot
        return True

    def publish(self, msg):
        """Publish ``msg`` (a message or its CDR bytes)."""
        self.publisher.publish(msg)


def answered_stamp(msg):
    """Return the stamp [ns] of the joint state a command answers, or None if it names none."""
    dims = msg.layout.dim
    if len(dims) and dims[0].label.startswith(ANSWERS):
        try:
            return int(dims[0].label[len(ANSWERS):])
        except ValueError:
            return None
    return None


def float64_array_cdr(values, label=''):
    """
    Return a std_msgs/Float64MultiArray of ``values`` (float64) and one dim labelled ``label``.

    The serialized message (CDR, little endian): a publisher sends these bytes as
    they are, which spares rclpy building its message object for every command
    (docs/performance.md, "The controller's callback").
    """
    n = len(values)
    text = label.encode() + b'\0'
    head = struct.pack('<4sII', b'\0\1\0\0', 1, len(text)) + text
    head += b'\0' * (-len(head) % 4) + struct.pack('<IIII', n, n, 0, n)
    if n:   # the data are 8-aligned from the start of the body, 4 bytes after the start
        head += b'\0' * (-(len(head) - 4) % 8)
    return head + values.astype('<f8', copy=False).tobytes()


def subscribe_decoded(node, msg_type, topic, callback, qos, decode=None):
    """
    Subscribe ``node`` raw to ``topic``; return the subscription.

    ``callback`` gets each message as ``decode`` (CDR bytes to a message) returns it,
    by default as rosbags decodes it: the fields of ``msg_type``, with sequences of
    numbers as NumPy arrays.  A message that does not decode (a foreign publisher's
    bad CDR) is logged and dropped.
    """
    typename = '/'.join(msg_type.__module__.split('.')[:2] + [msg_type.__name__])
    decode = decode or (lambda raw: TYPESTORE.deserialize_cdr(raw, typename))

    def on_raw(raw):
        try:
            message = decode(raw)
        except (SerdeError, ValueError, struct.error) as err:
            node.get_logger().warning(f'{topic}: dropped a message that does not decode: '
                                      f'{err}', throttle_duration_sec=2.0)
            return
        callback(message)

    return node.create_subscription(msg_type, topic, on_raw, qos, raw=True)


def state_labels(m, p, p2, n):
    """Return the component names of one ~/state record, in order."""
    return (['t'] + [f'e_{i}' for i in range(m)] + [f'phi_hat_{i}' for i in range(p)]
            + [f'phi_j_hat_{i}' for i in range(p2)] + [f'tau_bound_{i}' for i in range(n)]
            + [f'tau_{i}' for i in range(n)])


def split_state(labels, data):
    """Split one ~/state record into {'t': float, 'e': array, 'phi_hat': array, ...}."""
    out = {}
    for name, value in zip(labels, data):
        key = name if name == 't' else name.rsplit('_', 1)[0]
        out.setdefault(key, []).append(value)
    return {k: (v[0] if k == 't' else v) for k, v in out.items()}
