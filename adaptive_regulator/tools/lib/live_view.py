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
The live view's node: a running loop served to the Foxglove app over its WebSocket protocol.

The `view` command (tools/commands/view.py) runs it; docs/live_view.md tells how.
An ordinary ROS node on the loop's domain (ROS_DOMAIN_ID): it subscribes raw
and best-effort to the loop's topics and hands the CDR bytes as received to an
in-process Foxglove WebSocket server, with each topic's ros2msg schema, so the
app decodes them as it decodes a bag.  It adds /tf, the link frames that the
URDF on /robot_description and the joint states give (robot_state_publisher's
work, on a timer at 30 Hz), and /view/boxes, the estimates' boxes of the loop's
parameter files.  The loop never waits for it: its readers are best-effort, the
command runs it niced (NICE there), and the server drops a slow client's oldest
messages (BACKLOG) instead of holding anything up.  Of the 1 kHz topics it reads
the nodes' copies at monitor_rate (topics.MONITORED, 100 Hz), and serves them under
the loop's names: a reader of the 1 kHz topics themselves cost the lockstep loop 17 %
of its speed on 2 cores (docs/live_view.md#what-it-costs-the-loop).  With
``full_rate`` it reads those, for a loop whose nodes publish no copies.
"""

import io
import json
import time

from diagnostic_msgs.msg import DiagnosticArray
import foxglove
from foxglove.websocket import ServerListener
from geometry_msgs.msg import PoseStamped
import numpy as np
from rclpy.node import Node
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import MarkerArray
import yourdfpy

from ...core.urdf_model import rpy_matrix
from ...nodes import markers, topics

PORT = 8765         # the Foxglove app's default for a Foxglove WebSocket connection
TF = '/tf'
BOXES = '/view/boxes'
FORWARDED = {topics.JOINT_STATES: JointState, topics.POSE: PoseStamped,
             topics.COMMANDS: Float64MultiArray, topics.STATE: Float64MultiArray,
             topics.DIAGNOSTICS: DiagnosticArray, topics.MARKERS: MarkerArray,
             topics.PLANT_MARKERS: MarkerArray, topics.ROBOT_DESCRIPTION: String}
SERVED = {**{t: f'{c.__module__.split(".")[0]}/msg/{c.__name__}' for t, c in FORWARDED.items()},
          TF: 'tf2_msgs/msg/TFMessage'}
BOX_NAMES = ('phi_lower', 'phi_upper', 'phi_j_lower', 'phi_j_upper')
BOX_SCHEMA = {'type': 'object', 'title': 'estimate boxes',
              'properties': {name: {'type': 'array', 'items': {'type': 'number'}}
                             for name in BOX_NAMES}}
BOX_PERIOD = 1.0    # [s] between copies of the boxes: a plot draws them as lines
BACKLOG = 1024      # messages queued per client; the oldest go first (about 0.25 s of the loop)
NO_LOOP_AFTER = 5.0     # [s] without a publisher of the joint states read: say so, once


def schema(msgtype):
    """Return the Foxglove schema of ``msgtype``: the ros2msg text a bag's mcap carries."""
    text, _ = topics.TYPESTORE.generate_msgdef(msgtype, ros_version=2)
    return foxglove.Schema(name=msgtype, encoding='ros2msg', data=text.encode())


class Frames:
    """The link frames of a URDF: parent -> child transforms at joint positions, as /tf."""

    def __init__(self, urdf_text, frame, rotation):
        """Parse ``urdf_text``; its root link hangs in ``frame``, rotated by ``rotation``."""
        robot = yourdfpy.URDF.load(io.StringIO(urdf_text), build_scene_graph=False,
                                   load_meshes=False, load_collision_meshes=False).robot
        children = {joint.child for joint in robot.joints}
        root = next(link.name for link in robot.links if link.name not in children)
        self.fixed = [(frame, root, np.zeros(3), Rotation.from_matrix(rotation))]
        self.joints = []    # (name, parent, child, offset, turn, unit axis, type)
        for joint in robot.joints:
            origin = np.eye(4) if joint.origin is None else joint.origin
            offset, turn = origin[:3, 3], Rotation.from_matrix(origin[:3, :3])
            if joint.type == 'fixed':
                self.fixed.append((joint.parent, joint.child, offset, turn))
            else:
                axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else joint.axis
                self.joints.append((joint.name, joint.parent, joint.child, offset, turn,
                                    axis / np.linalg.norm(axis), joint.type))

    def transforms(self, positions):
        """Return (parent, child, translation, Rotation) of every joint at ``positions``."""
        out = list(self.fixed)
        for name, parent, child, offset, turn, axis, kind in self.joints:
            q = positions.get(name, 0.0)
            if kind == 'prismatic':
                out.append((parent, child, offset + turn.apply(axis * q), turn))
            else:       # revolute, continuous
                out.append((parent, child, offset, turn * Rotation.from_rotvec(axis * q)))
        return out


def tf_message(transforms, stamp):
    """Return the CDR bytes of the tf2_msgs/msg/TFMessage of ``transforms`` at ``stamp``."""
    types = topics.TYPESTORE.types
    header = types['std_msgs/msg/Header']
    vector, quaternion = types['geometry_msgs/msg/Vector3'], types['geometry_msgs/msg/Quaternion']
    stamped = [types['geometry_msgs/msg/TransformStamped'](
        header=header(stamp=stamp, frame_id=parent), child_frame_id=child,
        transform=types['geometry_msgs/msg/Transform'](
            translation=vector(*(float(v) for v in translation)),
            rotation=quaternion(*(float(v) for v in rotation.as_quat()))))
        for parent, child, translation, rotation in transforms]
    message = types['tf2_msgs/msg/TFMessage'](transforms=stamped)
    return bytes(topics.TYPESTORE.serialize_cdr(message, 'tf2_msgs/msg/TFMessage'))


def boxes_message(config):
    """Return the JSON of the estimates' boxes: {'phi_lower': [...], ...} (BOX_SCHEMA)."""
    values = (config.phi_box.lower, config.phi_box.upper, config.phi_j_box.lower,
              config.phi_j_box.upper)
    return json.dumps({name: np.asarray(v, dtype=float).tolist()
                       for name, v in zip(BOX_NAMES, values)}).encode()


class Latched(ServerListener):
    """The last message of topics sent once (/robot_description), for later subscribers."""

    def __init__(self, channels):
        """Keep messages of ``channels`` ({topic: foxglove.Channel})."""
        self.channels, self.last = channels, {}

    def keep(self, topic, raw):
        """Send ``raw`` on ``topic`` now, and to each later subscriber."""
        self.last[topic] = raw
        self.channels[topic].log(raw, log_time=time.time_ns())

    def on_subscribe(self, client, channel):
        """Send a new subscriber the last message of its channel (a ServerListener method)."""
        raw = self.last.get(channel.topic)
        if raw is not None:
            self.channels[channel.topic].log(raw, log_time=time.time_ns())


class ViewNode(Node):
    """Forward the loop's topics to Foxglove WebSocket clients, with /tf and the boxes."""

    def __init__(self, port=PORT, host='127.0.0.1', frame='world', camera_rpy=(0.0, 0.0, 0.0),
                 config=None, full_rate=False, **kwargs):
        """Start the server on ``host``:``port``; ValueError (exit code 2) if it cannot bind."""
        super().__init__('view', **kwargs)
        self.frame, self.rotation = frame, rpy_matrix(camera_rpy)
        self.full_rate = full_rate
        self.frames, self.joint_state = None, None
        self.channels = {topic: foxglove.Channel(topic, schema=schema(msgtype),
                                                 message_encoding='cdr')
                         for topic, msgtype in SERVED.items()}
        if config is not None:
            self.channels[BOXES] = foxglove.Channel(BOXES, schema=BOX_SCHEMA,
                                                    message_encoding='json')
            self.boxes = boxes_message(config)
            self.create_timer(BOX_PERIOD, self.publish_boxes)
        self.latched = Latched(self.channels)
        try:
            self.server = foxglove.start_server(name='adaptive_regulator view', host=host,
                                                port=port, message_backlog_size=BACKLOG,
                                                server_listener=self.latched)
        except RuntimeError as err:
            raise ValueError(f'cannot serve on {host}:{port} ({err}); is another view or '
                             'foxglove_bridge there? Pass --port with a free one') from None
        for topic, msg_type in FORWARDED.items():
            qos = topics.DESCRIPTION_QOS if topic == topics.ROBOT_DESCRIPTION \
                else topics.SENSOR_QOS
            self.create_subscription(msg_type, self.source(topic), self._forwarder(topic), qos,
                                     raw=True)
        self.create_timer(1.0 / markers.RATE, self.publish_tf)
        self.waiting = self.create_timer(NO_LOOP_AFTER, self.check_loop)
        read = 'the 1 kHz topics' if full_rate else f'their {topics.MONITOR} copies'
        self.get_logger().info(f'serving {len(self.channels)} channels on ws://{host}:'
                               f'{self.server.port}, read from {read} (Foxglove app: Open '
                               'connection, Foxglove WebSocket; layout: '
                               'config/foxglove_layout.json)')

    def source(self, topic):
        """Return the topic read for ``topic``: its monitor copy, unless full_rate."""
        monitored = topic in topics.MONITORED and not self.full_rate
        return topics.monitor_topic(topic) if monitored else topic

    def _forwarder(self, topic):
        channel = self.channels[topic]
        if topic == topics.ROBOT_DESCRIPTION:
            def forward(raw):
                text = topics.TYPESTORE.deserialize_cdr(raw, SERVED[topic]).data
                try:
                    self.frames = Frames(text, self.frame, self.rotation)
                except Exception as err:    # noqa: B902 (whatever the URDF parser raises)
                    self.get_logger().error(f'{topic}: no /tf, the URDF does not parse: {err}')
                self.latched.keep(topic, raw)
        elif topic == topics.JOINT_STATES:
            def forward(raw):
                self.joint_state = raw
                channel.log(raw, log_time=time.time_ns())
        else:
            def forward(raw):
                channel.log(raw, log_time=time.time_ns())
        return forward

    def publish_tf(self):
        """Send the link frames of the newest joint state (30 Hz, off the loop's path)."""
        raw, channel = self.joint_state, self.channels[TF]
        if raw is None or self.frames is None or not channel.has_sinks():
            return
        state = topics.TYPESTORE.deserialize_cdr(raw, SERVED[topics.JOINT_STATES])
        positions = dict(zip(state.name, state.position.tolist()))
        channel.log(tf_message(self.frames.transforms(positions), state.header.stamp),
                    log_time=time.time_ns())

    def publish_boxes(self):
        """Send the boxes again (every BOX_PERIOD s)."""
        if self.channels[BOXES].has_sinks():
            self.channels[BOXES].log(self.boxes, log_time=time.time_ns())

    def check_loop(self):
        """Say once, after NO_LOOP_AFTER s, that no loop publishes on this domain."""
        self.destroy_timer(self.waiting)
        source = self.source(topics.JOINT_STATES)
        if self.joint_state is not None or self.count_publishers(source):
            return
        if source != topics.JOINT_STATES and self.count_publishers(topics.JOINT_STATES):
            self.get_logger().warning(
                f'{topics.JOINT_STATES} has a publisher but {source} none after '
                f"{NO_LOOP_AFTER:g} s: the plant's monitor_rate is 0, or it is not this "
                "suite's sim; set monitor_rate, or start view with --full-rate")
            return
        self.get_logger().warning(
            f'no loop here: nothing publishes {source} on this ROS_DOMAIN_ID '
            f'after {NO_LOOP_AFTER:g} s; start the loop (demo, launch), or start view '
            "with the loop's ROS_DOMAIN_ID (and ROS_AUTOMATIC_DISCOVERY_RANGE)")

    def destroy_node(self):
        """Stop the server (its clients are disconnected), then destroy the node."""
        self.server.stop()
        super().destroy_node()
