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

"""PyBullet's C output stays out of the commands' lines; what it meant is said once."""

import pathlib
import subprocess
import sys

from adaptive_regulator.core.plant import JointFriction
import numpy as np
from sim_bridge import pybullet_arm
from sim_bridge.pybullet_arm import notes, PyBulletArm

BIN = pathlib.Path(sys.executable).parent
# A tip link without <inertial> (massless by the URDF specification).
URDF = """<robot name="two">
  <link name="base"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0"
    ixz="0" iyz="0"/></inertial></link>
  <link name="arm"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.01"
    iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit effort="10" velocity="10" lower="-3" upper="3"/></joint>
  <joint name="j2" type="fixed"><parent link="arm"/><child link="tip"/>
    <origin xyz="1 0 0"/></joint>
</robot>
"""


def test_a_command_that_imports_pybullet_prints_no_banner():
    out = subprocess.run([str(BIN / 'bound'), '--help'], capture_output=True, text=True,
                         check=True)
    assert out.stdout.startswith('usage: bound') and not out.stderr


def test_pybullets_urdf_warnings_become_one_note_each(tmp_path, capfd, monkeypatch):
    path = tmp_path / 'two.urdf'
    path.write_text(URDF)
    monkeypatch.setattr(pybullet_arm, '_SAID', set())
    for _ in range(2):      # said once per process
        PyBulletArm(str(path), 'tip', [0, 0, 0], [0, 0, 0],
                    JointFriction(np.zeros(1), np.zeros(1)), [0.0], [0.0], 1e-3).close()
    out, err = capfd.readouterr()
    assert (out, err) == ('', 'note: two.urdf: no <inertial> on tip: massless, as the URDF '
                          'specification says\n')


def test_notes_name_the_links_and_pass_on_what_they_do_not_know(tmp_path):
    path = tmp_path / 'two.urdf'
    path.write_text(URDF)
    where = 'b3Warning[examples/Importers/ImportURDFDemo/BulletUrdfImporter.cpp,467]:\n'
    output = (f'{where}Bad inertia tensor properties, setting inertia to zero for link: '
              f'link_2{where}Bad inertia tensor properties, setting inertia to zero for link: '
              'link_1\nb3Printf: something else\n')
    assert notes(str(path), output) == [
        'two.urdf: PyBullet rejects the inertia tensor of link_1, link_2 as not physical and '
        'simulates it with zero inertia', 'pybullet: something else']
