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

"""URDF texts of plants: a planar n-link arm of uniform rods, and a URDF arm varied."""

import xml.etree.ElementTree as ElementTree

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


def varied_urdf(path, mass_scale, origins):
    """
    Return the text of the URDF at ``path`` with other masses and joint origins: one plant.

    ``mass_scale`` {link: factor} scales the link's mass and its inertia tensor
    (the same shape, denser or lighter); ``origins`` {joint: {axis index:
    value}} replaces components of the joint's origin xyz, which moves the child
    link and all it carries.  Visual and collision geometry are dropped: the
    mesh paths are relative to the file's folder, and the plant touches nothing
    (PyBullet loads without self-collision), so the dynamics do not change.
    """
    tree = ElementTree.parse(urdf_file(path))
    robot = tree.getroot()
    for link in robot.iter('link'):
        for tag in ('visual', 'collision'):
            for element in link.findall(tag):
                link.remove(element)
        factor = mass_scale.get(link.get('name'))
        inertial = link.find('inertial')
        if factor is None or inertial is None:
            continue
        mass = inertial.find('mass')
        mass.set('value', repr(float(mass.get('value')) * float(factor)))
        inertia = inertial.find('inertia')
        if inertia is not None:
            for key, value in inertia.attrib.items():
                inertia.set(key, repr(float(value) * float(factor)))
    joints = {joint.get('name'): joint for joint in robot.iter('joint')}
    for name, components in origins.items():
        origin = joints[name].find('origin')
        if origin is None:
            origin = ElementTree.SubElement(joints[name], 'origin')
        xyz = [float(v) for v in origin.get('xyz', '0 0 0').split()]
        for axis, value in components.items():
            xyz[axis] = float(value)
        origin.set('xyz', ' '.join(repr(v) for v in xyz))
    return ElementTree.tostring(robot, encoding='unicode')
