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
The plant's messages serialized once, their stamps and numbers rewritten in place.

The plant publishes these bytes: rclpy then converts no Python message at each
publish (docs/performance.md, "The plant's step").
"""

import re
import struct

from adaptive_regulator.nodes import markers
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
import numpy as np
from rclpy.serialization import serialize_message

# A stamp that no real one equals, to find the stamps in a template's bytes.
SENTINEL_STAMP = Time(sec=2_000_000_011, nanosec=999_999_937)


class PrebuiltCdr:
    """
    A message serialized once (CDR, little endian), its stamp and numbers refilled in place.

    The plant's messages keep their layout from step to step (the joint names, the
    frame): publishing these bytes spares rclpy converting a Python message at every
    publish (docs/performance.md, "The plant's step").  Built field by field in the
    message's order; the stamp is the first field of each.
    """

    def __init__(self):
        self.data = bytearray(b'\0\1\0\0')     # the encapsulation: CDR, little endian
        self.uint32(0)
        self.uint32(0)                          # the stamp, refilled by fill()
        self.offsets = []                       # where fill()'s arrays go

    def _align(self, size):
        self.data += bytes(-(len(self.data) - 4) % size)    # from the body's start

    def uint32(self, value):
        """Append an unsigned 32-bit integer."""
        self._align(4)
        self.data += struct.pack('<I', value)

    def string(self, text):
        """Append a string."""
        encoded = text.encode() + b'\0'
        self.uint32(len(encoded))
        self.data += encoded

    def doubles(self, values, sequence=True, refilled=True):
        """Append float64 ``values`` (as a sequence: with its length); fill() refills them."""
        values = np.asarray(values, dtype='<f8')
        if sequence:
            self.uint32(len(values))
        if len(values):
            self._align(8)
        if refilled:
            self.offsets.append((len(self.data), len(self.data) + 8 * len(values)))
        self.data += values.tobytes()

    def fill(self, nanoseconds, *arrays):
        """Return the bytes with stamp ``nanoseconds`` and float64 ``arrays`` in their places."""
        struct.pack_into('<iI', self.data, 4, nanoseconds // 10 ** 9, nanoseconds % 10 ** 9)
        for (begin, end), values in zip(self.offsets, arrays):
            self.data[begin:end] = np.asarray(values, dtype='<f8').tobytes()
        return bytes(self.data)


def joint_state_cdr(names):
    """Return the PrebuiltCdr of a JointState of joints ``names`` (no frame): q, qdot, effort."""
    cdr = PrebuiltCdr()
    cdr.string('')
    cdr.uint32(len(names))
    for name in names:
        cdr.string(name)
    for _ in range(3):
        cdr.doubles(np.zeros(len(names)))
    return cdr


def pose_cdr(frame_id):
    """Return the PrebuiltCdr of a PoseStamped in ``frame_id``, unrotated: its position."""
    cdr = PrebuiltCdr()
    cdr.string(frame_id)
    cdr.doubles(np.zeros(3), sequence=False)
    cdr.doubles([0.0, 0.0, 0.0, 1.0], sequence=False, refilled=False)
    return cdr


class ArmMarkersCdr:
    """
    The arm's MarkerArray of markers.arm, serialized once by rclpy; fill() rewrites it.

    The message has dozens of fields and only its stamps and points change: they
    are found in the template's bytes by sentinel values (a stamp, and numbers
    that no other field holds) and rewritten there.  Building and converting the
    message cost the plant more than a step, on the thread of its steps
    (docs/performance.md, "The plant's step").
    """

    def __init__(self, namespace, frame, count):
        """Lay out the markers of an arm through ``count`` points (base ... tip) in ``frame``."""
        chain = 1e9 + np.arange(3.0 * count).reshape(count, 3)     # the line strip
        joints, tip = chain[:-1] + 0.5, chain[-1] + 0.25           # distinct from it
        strip, spheres, sphere = markers.arm(namespace, frame, SENTINEL_STAMP, chain)
        spheres.points = [Point(x=x, y=y, z=z) for x, y, z in joints]
        sphere.pose.position = Point(x=tip[0], y=tip[1], z=tip[2])
        data = serialize_message(markers.array([strip, spheres, sphere]))
        self.data = bytearray(data)
        sentinel = struct.pack('<iI', SENTINEL_STAMP.sec, SENTINEL_STAMP.nanosec)
        self.stamps = [found.start() for found in re.finditer(re.escape(sentinel), data)]
        self.blocks = [data.index(block.astype('<f8').tobytes()) for block in (chain, joints, tip)]

    def fill(self, nanoseconds, points):
        """Return the bytes with stamp ``nanoseconds`` and the arm through ``points``."""
        for offset in self.stamps:
            struct.pack_into('<iI', self.data, offset, nanoseconds // 10 ** 9,
                             nanoseconds % 10 ** 9)
        points = np.asarray(points, dtype='<f8')
        for offset, block in zip(self.blocks, (points, points[:-1], points[-1])):
            self.data[offset:offset + block.nbytes] = block.tobytes()
        return bytes(self.data)
