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

"""The bags this project writes name the ROS distribution in every copy of their metadata."""

import sqlite3

from adaptive_regulator.nodes.bag_writer import DISTRO, JazzyWriter
from adaptive_regulator.nodes.topics import TYPESTORE
from mcap.reader import make_reader
import pytest
from rosbags.rosbag2 import Reader, StoragePlugin
import yaml


def write_bag(path, storage):
    """Write a bag of three std_msgs/String messages."""
    msg_type = 'std_msgs/msg/String'
    with JazzyWriter(path, version=9, storage_plugin=storage) as writer:
        conn = writer.add_connection('/chatter', msg_type, typestore=TYPESTORE)
        for k in range(3):
            msg = TYPESTORE.types[msg_type](data=f'hello {k}')
            writer.write(conn, k, TYPESTORE.serialize_cdr(msg, msg_type))


@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_metadata_names_jazzy(tmp_path, storage):
    bag = tmp_path / 'bag'
    write_bag(bag, storage)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['ros_distro'] == DISTRO == 'jazzy'
    assert info['message_count'] == 3
    with Reader(bag) as reader:         # the rest of the metadata still reads
        assert reader.ros_distro == 'jazzy' and reader.message_count == 3
    if storage == StoragePlugin.SQLITE3:
        with sqlite3.connect(bag / 'bag.db3') as db:
            assert db.execute('SELECT ros_distro FROM schema').fetchall() == [('jazzy',)]
            stored = db.execute('SELECT metadata FROM metadata').fetchone()[0]
    else:
        with open(bag / 'bag.mcap', 'rb') as stream:
            records = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}
        stored = records['rosbag2']['serialized_metadata']
    assert yaml.safe_load(stored)['ros_distro'] == 'jazzy'
