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
Record topics into a rosbag2 bag, for installs without rosbag2_py (`ros2 bag record`).

    record [-o BAG_DIR] [--storage mcap|sqlite3] [--commit-period S] [--wait S]
           TOPIC[:pkg/msg/Type] ...

A topic is subscribed once it has a publisher, with the type, reliability and
durability its publishers offer; a topic given with its type is subscribed at
once, reliably unless a best-effort publisher is already there.  The CDR bytes
are stored as received, stamped with the receive time (system clock, ns), and
the publishers' QoS goes into the bag as offered_qos_profiles.  It logs
'recording N topics' once every topic is subscribed; at debug level also each
subscription and 'TOPIC: N publisher(s) matched' as matches change (demo reads
those, tools/lib/dds_run.py).  SIGINT or SIGTERM closes the bag (metadata.yaml).
A sqlite3 bag is committed every commit period, so after SIGKILL what was
committed stays readable through ``bag_recover``; an mcap bag is not.
"""

import importlib
import json
import os
import sys
import time

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin

from .arguments import new_path, PARAMETERS_PAGE, Parser, positive_float
from .bag_writer import JazzyWriter
from .spin import spin_node
from .topics import TYPESTORE

REPORT_EVERY = 5.0  # [s] between "still waiting" lines
DRAIN = 0.25        # [s] of writing on after SIGINT/SIGTERM
DEPTH = 10000       # messages each reader keeps, 10 s at 1 kHz (the limits: nodes/spin.py)


def message_class(msgtype):
    """Import the Python class of 'pkg/msg/Name'; ValueError if it or its bag schema is unknown."""
    try:
        package, kind, name = msgtype.split('/')
        cls = getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        raise ValueError(f"unknown message type '{msgtype}'") from None
    if msgtype not in TYPESTORE.fielddefs:
        raise ValueError(f"'{msgtype}' is not in the rosbags typestore of Jazzy")
    return cls


def _qos_time(duration):
    return QosTime(*divmod(duration.nanoseconds, 10**9))


def bag_qos(profile):
    """Convert an rclpy QoSProfile to the rosbags Qos (the rmw enum values are the same)."""
    return Qos(QosHistory(profile.history.value), profile.depth,
               QosReliability(profile.reliability.value), QosDurability(profile.durability.value),
               _qos_time(profile.deadline), _qos_time(profile.lifespan),
               QosLiveliness(profile.liveliness.value),
               _qos_time(profile.liveliness_lease_duration),
               profile.avoid_ros_namespace_conventions)


def reader_qos(offers):
    """
    Return the subscription QoS for the publishers' profiles ``offers``.

    Reliable only if every publisher is: a reliable reader does not match a
    best-effort writer, and a best-effort reader drops samples under load.  The
    depth absorbs ten seconds at 1 kHz before a reliable reader loses samples.
    """
    reliable = all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = bool(offers) and all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                   for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class Recorder(Node):
    """Subscribe raw to topics as they appear and write every message into a bag."""

    def __init__(self, topics, bag_path, storage='mcap', wait=None, commit_period=0.5,
                 **kwargs):
        """Open the bag; ``topics`` are names, optionally 'name:pkg/msg/Type'."""
        super().__init__('recorder', **kwargs)
        self.pending = {}
        for spec in topics:
            name, _, msgtype = spec.partition(':')
            if msgtype:
                message_class(msgtype)      # a typo fails here, with exit code 2
            self.pending[self.resolve_topic_name(name)] = msgtype or None
        self.bag_path = bag_path
        self.writer = JazzyWriter(bag_path, version=9,
                                  storage_plugin=StoragePlugin[storage.upper()])
        self.writer.open()
        if storage == 'sqlite3':
            # rosbags commits only at close; committing here bounds what a SIGKILL loses.
            self.create_timer(commit_period, self.writer.storage.conn.commit)
        self.deadline = None if wait is None else time.monotonic() + wait
        self.next_report = 0.0
        self.matched = {}   # topic: [subscription, connection, publishers matched, type]
        self.lost = {}      # topic: samples the middleware reported lost
        self.create_timer(0.1, self.discover)

    def discover(self):
        """Subscribe to pending topics that have publishers now; log matches; obey --wait."""
        for topic, entry in self.matched.items():
            count = entry[0].get_publisher_count()
            if count != entry[2]:
                entry[2] = count
                self.get_logger().debug(f'{topic}: {count} publisher(s) matched')
        if not self.pending:
            return
        changed = False
        for topic, msgtype in list(self.pending.items()):
            offers = self.get_publishers_info_by_topic(topic)
            types = sorted({o.topic_type for o in offers})
            if not (msgtype or types):
                continue
            msgtype = msgtype or types[0]
            if set(types) - {msgtype}:
                self.get_logger().warn(f'{topic} has publishers of types {types}; '
                                       f'recording {msgtype} only')
            self.subscribe(topic, msgtype, [o.qos_profile for o in offers
                                            if o.topic_type == msgtype])
            del self.pending[topic]
            changed = True
        now = time.monotonic()
        if not self.pending:
            self.get_logger().info(f'recording {len(self.matched)} topics '
                                   f'to {self.bag_path}')
        elif self.deadline is not None and now > self.deadline:
            self.get_logger().error(f'no publisher appeared for {", ".join(self.pending)}')
            raise SystemExit(1)
        elif changed or now >= self.next_report:
            self.next_report = now + REPORT_EVERY
            self.get_logger().info(f'waiting for {", ".join(self.pending)}')

    def subscribe(self, topic, msgtype, offers):
        """Add a raw subscription that writes into the topic's bag connection."""
        qos = reader_qos(offers)
        # The EventsExecutor cannot hand out the rmw receive stamp, so stamp on arrival.
        sub = self.create_subscription(
            message_class(msgtype), topic,
            lambda raw: self.writer.write(self.connection(topic), time.time_ns(), raw),
            qos, raw=True, event_callbacks=SubscriptionEventCallbacks(
                message_lost=lambda info: self.on_lost(topic, info)))
        self.matched[topic] = [sub, None, 0, msgtype]
        self.get_logger().debug(f'subscribed to {topic} ({msgtype}, '
                                f'{qos.reliability.name.lower()})')

    def on_lost(self, topic, info):
        """Count and log samples that the middleware reports lost for ``topic``."""
        if not info.total_count_change:     # Fast DDS also reports events that lost none
            return
        self.lost[topic] = self.lost.get(topic, 0) + info.total_count_change
        self.get_logger().warning(f'{topic}: lost {info.total_count_change} sample(s), '
                                  f'{self.lost[topic]} in all (the recorder fell behind)')

    def connection(self, topic):
        """
        Return the topic's bag connection, adding it on first use.

        Added with the first message, not at subscription, so that the QoS of the
        publishers (which may start after the recorder) goes into the bag.
        """
        entry = self.matched[topic]
        if entry[1] is None:
            offers = [o.qos_profile for o in self.get_publishers_info_by_topic(topic)
                      if o.topic_type == entry[3]]
            entry[1] = self.writer.add_connection(
                topic, entry[3], typestore=TYPESTORE, serialization_format='cdr',
                offered_qos_profiles=[bag_qos(o) for o in offers])
        return entry[1]

    def destroy_node(self):
        """Write what DDS delivered but the executor has not run, close the bag, log counts."""
        for topic, (sub, *_) in self.matched.items():
            conn = self.connection(topic)   # a topic without messages is still in the bag
            with sub.handle:
                while (taken := sub.handle.take_message(sub.msg_type, True)) is not None:
                    self.writer.write(conn, taken[1]['received_timestamp'], taken[0])
        # What the middleware reported lost, per topic, goes into metadata.yaml as well.
        self.writer.set_custom_data('lost_samples', json.dumps(self.lost, sort_keys=True))
        self.writer.close()
        counts = ', '.join(f'{c.topic}: {self.writer.counts[c.id]}'
                           for c in self.writer.connections)
        lost = ', '.join(f'{t}: {n}' for t, n in sorted(self.lost.items())) or 'none'
        self.get_logger().info(f'closed {self.bag_path} ({counts or "no topics"}); lost: {lost}')
        super().destroy_node()


def parse_args(argv):
    """Parse the non-ROS command line."""
    parser = Parser(prog='record', description=__doc__.split('\n\n')[0].strip(),
                    epilog="ROS arguments go after --ros-args; the nodes' parameters: "
                    f'{PARAMETERS_PAGE}.')
    parser.add_argument('topics', nargs='+', metavar='TOPIC',
                        help='topic name, or name:pkg/msg/Type to skip type discovery')
    parser.add_argument('-o', '--output', type=new_path, help='bag folder to create (default: '
                        'rosbag2_YYYY_MM_DD-HH_MM_SS here, as ros2 bag record names it)')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    parser.add_argument('--commit-period', type=positive_float, default=0.5, metavar='S',
                        help='sqlite3: commit every S seconds, so that a killed recorder '
                        'loses at most the last S seconds (default: 0.5)')
    parser.add_argument('--wait', type=positive_float, metavar='S',
                        help='exit with an error if a topic has no publisher after S seconds '
                        '(default: wait for ever)')
    return parser.parse_args(argv)


def main(args=None):
    """Record until SIGINT or SIGTERM; return the exit code."""
    opts = parse_args(remove_ros_args(args if args is not None else sys.argv)[1:])
    bag = opts.output or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
    print(f'bag: {os.path.abspath(bag)}', flush=True)
    # The drain writes what already arrived when the signal came, so nothing acknowledged
    # by the recorder's reader is lost.
    return spin_node(
        lambda: Recorder(opts.topics, bag, opts.storage, opts.wait, opts.commit_period),
        'recorder', args, drain=DRAIN)


if __name__ == '__main__':
    sys.exit(main())
