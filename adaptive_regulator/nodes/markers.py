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
MarkerArrays that show an arm in RViz and Foxglove without /tf (docs/nodes.md#markers).

An arm is a line strip through its points (base, joints, end effector) and a
sphere on each joint; a point is one sphere.  Points are in the task frame, 2-D
(planar arms, z = 0) or 3-D.
"""

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

RATE = 30.0         # [Hz, wall clock] off the 1 kHz control path: a timer of its own
# Writer history: 10 s at RATE, as the 1 kHz topics keep 10 s (topics.PUBLISH_QOS); with 10,
# a recorder 0.3 s behind lost markers (the 10-min soak, docs/recording.md).
DEPTH = 300
LINK_WIDTH = 0.02   # [m]
JOINT_SIZE = 0.05   # [m]
POINT_SIZE = 0.06   # [m]
LIFETIME = Duration(sec=1)     # a marker from a node that stopped fades out

COLORS = {'believed': ColorRGBA(r=0.9, g=0.5, b=0.1, a=0.9),
          'true': ColorRGBA(r=0.2, g=0.4, b=0.9, a=0.9),
          'setpoint': ColorRGBA(r=0.1, g=0.7, b=0.2, a=1.0),
          'measured': ColorRGBA(r=0.8, g=0.1, b=0.1, a=1.0)}


def _points(points):
    return [Point(x=float(p[0]), y=float(p[1]), z=float(p[2]) if len(p) > 2 else 0.0)
            for p in points]


def _marker(namespace, marker_id, kind, frame, stamp, size):
    marker = Marker(ns=namespace, id=marker_id, type=kind, action=Marker.ADD,
                    color=COLORS[namespace], lifetime=LIFETIME, frame_locked=False)
    marker.header.frame_id, marker.header.stamp = frame, stamp
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = marker.scale.z = size
    return marker


def arm(namespace, frame, stamp, points):
    """Return the markers of an arm through ``points`` (base first, end effector last)."""
    strip = _marker(namespace, 0, Marker.LINE_STRIP, frame, stamp, LINK_WIDTH)
    strip.points = _points(points)
    joints = _marker(namespace, 1, Marker.SPHERE_LIST, frame, stamp, JOINT_SIZE)
    joints.points = _points(points[:-1])
    tip = point(namespace, frame, stamp, points[-1], marker_id=2)
    return [strip, joints, tip]


def point(namespace, frame, stamp, position, marker_id=0):
    """Return one sphere at ``position``."""
    marker = _marker(namespace, marker_id, Marker.SPHERE, frame, stamp, POINT_SIZE)
    marker.pose.position = _points([position])[0]
    return marker


def array(markers):
    """Return the MarkerArray of ``markers``."""
    return MarkerArray(markers=list(markers))
