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

"""URDF of a planar n-link arm of uniform rods, revolute about z, moving in the x-y plane."""

from adaptive_regulator.params.build import urdf_file

# Mass 0 marks the fixed base (PyBullet warns about a link without inertial data).
_BASE = """<?xml version="1.0"?>
<robot name="planar_arm">
  <link name="base">
    <inertial>
      <mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
"""

_LINK = """  <link name="{name}">
    <inertial>
      <origin xyz="{half} 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/>
    </inertial>
    <visual>
      <origin xyz="{half} 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.02" length="{length}"/></geometry>
    </visual>
  </link>
"""

_JOINT = """  <joint name="{name}" type="continuous">
    <parent link="{parent}"/>
    <child link="{child}"/>
    <origin xyz="{offset} 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0" friction="0"/>
  </joint>
"""


def planar_arm_urdf(link_lengths, link_masses, joint_names):
    """
    Return the URDF text; link j's frame sits on joint j with the rod along its x axis.

    Inertia about the centre of mass: m L^2 / 12 across the rod, 0 along it (a
    thin rod).  No collision shapes: the links must not collide with each other.
    """
    parts = [_BASE]
    parent, offset = 'base', 0.0
    for j, (length, mass, joint) in enumerate(zip(link_lengths, link_masses, joint_names)):
        inertia = mass * length ** 2 / 12.0
        child = f'link{j + 1}'
        parts.append(_LINK.format(name=child, half=length / 2, mass=mass, length=length,
                                  inertia=inertia))
        parts.append(_JOINT.format(name=joint, parent=parent, child=child, offset=offset))
        parent, offset = child, length
    parts.append('</robot>\n')
    return ''.join(parts)


def robot_description(values):
    """Return the URDF text of the plant of parameter ``values``: the file's or the built-in's."""
    if values['urdf_path']:
        with open(urdf_file(values['urdf_path']), encoding='utf-8') as stream:
            return stream.read()
    return planar_arm_urdf(values['link_lengths'], values['link_masses'], values['joints'])


def root_link(values):
    """Return the name of the root link of the plant's URDF (the built-in arm's is 'base')."""
    if not values['urdf_path']:
        return 'base'
    import yourdfpy     # here: most of a node's start-up, not needed by the built-in arm
    robot = yourdfpy.URDF.load(urdf_file(values['urdf_path']), load_meshes=False,
                               build_scene_graph=False, load_collision_meshes=False).robot
    children = {joint.child for joint in robot.joints}
    return next(link.name for link in robot.links if link.name not in children)
