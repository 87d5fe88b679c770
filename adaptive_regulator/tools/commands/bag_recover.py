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
Recover the messages of a recording that was killed before it closed its bag.

    bag_recover BAG_DIR [-o OUTPUT_DIR]

A recorder killed by SIGKILL (or a power cut) never writes metadata.yaml, so
no reader opens the bag.  With ``record --storage sqlite3`` every message
committed before the kill is on disk (the recorder commits every
``--commit-period``, and SQLite commits are atomic; opening the database rolls
back the unfinished transaction).  This command copies those messages, raw and
in order, with their topics, types and QoS, into a new complete bag; the
original is left as it was.  An mcap bag cannot be recovered: the rosbags
writer keeps the open chunk (up to 1 MiB) in memory and writes the index and
footer only at close.
"""

import pathlib
import sqlite3
import sys

from rosbags.rosbag2 import Reader, StoragePlugin

from ...nodes.arguments import new_path, Parser
from ...nodes.bag_writer import JazzyWriter


def recover(bag, output=None):
    """Copy the committed messages of the killed sqlite3 bag ``bag`` into a new bag; return it."""
    bag = pathlib.Path(bag)
    if (bag / 'metadata.yaml').exists():
        raise ValueError(f'{bag} has a metadata.yaml: it is complete, open it directly')
    databases = sorted(bag.glob('*.db3'))
    if not databases:
        kind = 'an mcap bag' if any(bag.glob('*.mcap')) else 'no .db3 file'
        raise ValueError(f'{bag} holds {kind}; only sqlite3 bags (record --storage sqlite3) '
                         'can be recovered')
    output = pathlib.Path(output) if output else bag.with_name(bag.name + '_recovered')
    with sqlite3.connect(databases[0]) as db:    # a read rolls back a hot journal
        db.execute('SELECT count(*) FROM messages').fetchone()
    with Reader(databases[0]) as reader, \
            JazzyWriter(output, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        copies = {conn.id: writer.add_connection(
            conn.topic, conn.msgtype, msgdef=conn.msgdef.data, rihs01=conn.digest,
            serialization_format=conn.ext.serialization_format,
            offered_qos_profiles=conn.ext.offered_qos_profiles) for conn in reader.connections}
        for conn, stamp, raw in reader.messages():
            writer.write(copies[conn.id], stamp, raw)
    return output


def main(argv=None):
    """Recover BAG_DIR; exit 2 with the reason if it cannot be recovered."""
    parser = Parser(prog='bag_recover', description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', help='bag folder left by a killed recorder')
    parser.add_argument('-o', '--output', type=new_path,
                        help='bag folder to create (default: BAG_recovered)')
    opts = parser.parse_args(argv)
    try:
        out = recover(opts.bag, opts.output)
    except (ValueError, OSError, sqlite3.Error) as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    print(f'recovered bag: {out.resolve()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
