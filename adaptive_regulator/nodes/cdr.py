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
The controller's two inputs read straight from their CDR bytes: JointState and PoseStamped.

At 1 kHz the decode is a large part of the controller's callback: rosbags builds a
message object of every field (docs/performance.md, "The controller's callback").
These readers take only what the controller uses, and test_cdr holds them equal to
rosbags on the same bytes.  A message that does not parse raises ValueError.
"""

import struct
from typing import NamedTuple

import numpy as np

_HEAD = struct.Struct('<iiI')       # stamp.sec, stamp.nanosec, len(frame_id) + 1
_COUNT = struct.Struct('<I')
_XYZ = struct.Struct('<3d')


class JointStateSample(NamedTuple):
    """The fields of a sensor_msgs/JointState that the controller reads."""

    sec: int
    nanosec: int
    name: tuple
    position: np.ndarray
    velocity: np.ndarray


class PoseSample(NamedTuple):
    """The fields of a geometry_msgs/PoseStamped that the controller reads."""

    sec: int
    nanosec: int
    frame_id: str
    position: tuple             # (x, y, z)


def _header(raw):
    """Return (sec, nanosec, frame_id, offset after it); offsets count from the CDR body."""
    if raw[:2] != b'\0\1':          # CDR little endian
        raise ValueError('not little-endian CDR')
    sec, nanosec, size = _HEAD.unpack_from(raw, 4)
    end = 16 + size
    if size < 1 or end > len(raw):
        raise ValueError('frame_id runs past the message')
    return sec, nanosec, bytes(raw[16:end - 1]), end - 4


def _doubles(raw, at):
    """Return (a float64 sequence at body offset ``at``, the offset after it)."""
    at += -at % 4
    (count,) = _COUNT.unpack_from(raw, 4 + at)
    at += 4
    if count:
        at += -at % 8
    end = at + 8 * count
    if 4 + end > len(raw):
        raise ValueError('a sequence runs past the message')
    return np.frombuffer(raw, '<f8', count, 4 + at), end


class JointStateReader:
    """Decode JointState bytes; the joint names are parsed once per distinct name block."""

    def __init__(self):
        self._names_block, self._names = b'', ()

    def __call__(self, raw: bytes) -> JointStateSample:
        """Return the JointStateSample of the CDR bytes ``raw`` (any bytes-like object)."""
        sec, nanosec, _, at = _header(raw)
        at += -at % 4
        block = self._names_block
        if block and raw[4 + at:4 + at + len(block)] == block:
            at += len(block)
        else:
            start = at
            names, at = self._parse_names(raw, at)
            self._names_block, self._names = bytes(raw[4 + start:4 + at]), names
        position, at = _doubles(raw, at)
        velocity, _ = _doubles(raw, at)
        return JointStateSample(sec, nanosec, self._names, position, velocity)

    @staticmethod
    def _parse_names(raw, at):
        (count,) = _COUNT.unpack_from(raw, 4 + at)
        at += 4
        names = []
        for _ in range(count):
            at += -at % 4
            (size,) = _COUNT.unpack_from(raw, 4 + at)
            end = at + 4 + size
            if size < 1 or 4 + end > len(raw):
                raise ValueError('a joint name runs past the message')
            names.append(bytes(raw[4 + at + 4:4 + end - 1]).decode())
            at = end
        return tuple(names), at


def read_pose(raw: bytes) -> PoseSample:
    """Return the PoseSample of PoseStamped CDR bytes ``raw``."""
    sec, nanosec, frame, at = _header(raw)
    at += -at % 8
    if 4 + at + 56 > len(raw):
        raise ValueError('the pose runs past the message')
    return PoseSample(sec, nanosec, frame.decode(), _XYZ.unpack_from(raw, 4 + at))
