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

"""rosbags' bag Writer, naming the ROS distribution in the bag as rosbag2 does."""

from rosbags.rosbag2 import Writer
import yaml

DISTRO = 'jazzy'


def _with_distro(text):
    """Return the metadata YAML ``text`` with ros_distro set to DISTRO."""
    data = yaml.safe_load(text)
    info = data.get('rosbag2_bagfile_information', data)
    info['ros_distro'] = DISTRO
    return yaml.safe_dump(data, default_flow_style=False).strip()


class JazzyWriter(Writer):
    """
    A rosbags Writer whose bag says ``ros_distro: jazzy`` (docs/recording.md).

    rosbags 0.11.9 writes 'rosbags' into every copy of the metadata and has no
    option for it: metadata.yaml, the metadata the storage keeps (the mcap
    metadata record, the sqlite3 metadata table) and the sqlite3 schema table.
    Each copy is rewritten here, through the YAML, as the bag is closed.
    """

    def open(self):  # noqa: A003 (the method of rosbags.rosbag2.Writer)
        """Open the bag; a sqlite3 bag's schema table names the distribution at once."""
        super().open()
        if hasattr(self.storage, 'conn'):
            self.storage.conn.execute('UPDATE schema SET ros_distro = ?', (DISTRO,))
        close = self.storage.close
        self.storage.close = lambda version, text: close(version, _with_distro(text))

    def close(self):
        """Close the bag, then set the distribution in metadata.yaml."""
        super().close()
        tmp = self.metapath.with_suffix('.yaml.tmp')     # atomic, as rosbags writes it
        tmp.write_text(_with_distro(self.metapath.read_text('utf8')) + '\n', 'utf8')
        tmp.replace(self.metapath)
