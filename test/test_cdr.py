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

"""The controller's CDR readers against rosbags on the same bytes."""

import struct

from adaptive_regulator.nodes import cdr, topics
import numpy as np
import pytest

TYPES = topics.TYPESTORE.types
HEADER, TIME = TYPES['std_msgs/msg/Header'], TYPES['builtin_interfaces/msg/Time']


def _joint_state(names, frame, velocities, efforts=2):
    msg = TYPES['sensor_msgs/msg/JointState'](
        header=HEADER(stamp=TIME(sec=3, nanosec=999_999_999), frame_id=frame), name=names,
        position=np.arange(len(names)) * 1.5 - 2.0, velocity=np.arange(velocities) * 0.5,
        effort=np.ones(efforts))
    return msg, bytes(topics.TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))


@pytest.mark.parametrize('names, frame, velocities', [
    (['a', 'bb', 'ccc'], '', 3), (['joint1', 'joint2'], 'x', 0), ([], 'world', 0),
    ([f'lbr_iiwa_joint_{i}' for i in range(1, 8)], 'abcd', 7), (['j\u00e9'], 'base', 1)])
def test_joint_state_reader_equals_rosbags(names, frame, velocities):
    """Stamp, names, position and velocity as rosbags decodes them, first read and cached."""
    msg, raw = _joint_state(names, frame, velocities)
    read = cdr.JointStateReader()
    for sample in (read(raw), read(raw)):       # the second read takes the cached names
        assert (sample.sec, sample.nanosec) == (3, 999_999_999)
        assert sample.name == tuple(names)
        np.testing.assert_array_equal(sample.position, msg.position)
        np.testing.assert_array_equal(sample.velocity, msg.velocity)


def test_joint_state_reader_follows_a_change_of_names():
    read = cdr.JointStateReader()
    read(_joint_state(['a', 'b'], '', 2)[1])
    sample = read(_joint_state(['a', 'c', 'd'], '', 3)[1])
    assert sample.name == ('a', 'c', 'd') and sample.position.size == 3


def test_pose_reader_equals_rosbags():
    msg = TYPES['geometry_msgs/msg/PoseStamped'](
        header=HEADER(stamp=TIME(sec=5, nanosec=9), frame_id='world'),
        pose=TYPES['geometry_msgs/msg/Pose'](
            position=TYPES['geometry_msgs/msg/Point'](x=1.25, y=-2.0, z=3e-9),
            orientation=TYPES['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)))
    raw = bytes(topics.TYPESTORE.serialize_cdr(msg, 'geometry_msgs/msg/PoseStamped'))
    assert cdr.read_pose(raw) == (5, 9, 'world', (1.25, -2.0, 3e-9))


@pytest.mark.parametrize('cut', [0, 3, 12, 20, 40])
def test_truncated_bytes_raise_value_error(cut):
    """Bytes cut short are refused (the subscription logs and drops them), never misread."""
    _, raw = _joint_state(['joint1', 'joint2'], 'world', 2)
    with pytest.raises((ValueError, struct.error)):
        cdr.JointStateReader()(raw[:cut])
