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

import struct

import numpy as np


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
