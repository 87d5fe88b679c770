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

"""`new_config` from a xacro, from /robot_description, and at a robot's control rate."""

import contextlib
import os

from adaptive_regulator.nodes import topics
from adaptive_regulator.tools.commands import new_config
from adaptive_regulator.tools.lib import arm_setup
from adaptive_regulator.tools.lib.scenario import load_scenario
from conftest import five_joint_urdf
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from std_msgs.msg import String
import yaml

ARGS = ['--tip', 'flange', '--tool', '0', '0', '0.05']
# conftest.five_joint_urdf's arm, its rods written by one macro with a length parameter.
LENGTHS, MASSES = (0.32, 0.45, 0.38, 0.12, 0.08), (3.2, 2.6, 1.9, 0.8, 0.4)
AXES, EFFORTS = ('0 0 1', '0 1 0', '0 1 0', '0 0 1', '0 1 0'), (120, 120, 60, 15, 15)
XACRO = """<robot name="five" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="last" default="0.5"/>
  <xacro:macro name="rod" params="k parent length mass rod izz at axis effort">
    <link name="l${k}"><inertial><origin xyz="0 0 ${length / 2}"/><mass value="${mass}"/>
      <inertia ixx="${rod}" iyy="${rod}" izz="${izz}" ixy="0" ixz="0" iyz="0"/></inertial>
    </link>
    <joint name="j${k}" type="revolute"><parent link="${parent}"/><child link="l${k}"/>
      <origin xyz="0 0 ${at}"/><axis xyz="${axis}"/>
      <limit effort="${effort}" lower="-2.9" upper="2.9" velocity="3"/></joint>
  </xacro:macro>
  <link name="base"/>
{rods}
  <link name="flange"/><joint name="flange_joint" type="fixed"><parent link="l5"/>
    <child link="flange"/><origin xyz="0 0 $(arg last)"/></joint>
</robot>
"""


def rods():
    """Return the five macro calls of the xacro."""
    calls = []
    for k, (length, mass) in enumerate(zip(LENGTHS, MASSES)):
        calls.append(f'  <xacro:rod k="{k + 1}" parent="{"base" if k == 0 else f"l{k}"}" '
                     f'length="{length}" mass="{mass}" rod="{mass * length ** 2 / 12:.6f}" '
                     f'izz="{mass * 0.03 ** 2 / 2:.6f}" at="{0.05 if k == 0 else LENGTHS[k - 1]}" '
                     f'axis="{AXES[k]}" effort="{EFFORTS[k]}"/>')
    return '\n'.join(calls)


def same_arm(path):
    """Return a written config without what names its source: the URDF path and the command."""
    return [line for line in path.read_text().splitlines()
            if 'urdf_path:' not in line and 'new_config' not in line]


def test_a_xacro_gives_the_config_of_the_urdf_it_expands_to(tmp_path, capsys):
    urdf, xacro = tmp_path / 'five.urdf', tmp_path / 'five.urdf.xacro'
    urdf.write_text(five_joint_urdf())
    xacro.write_text(XACRO.replace('{rods}', rods()))
    assert new_config.main([str(urdf), *ARGS, '--output', str(tmp_path / 'from_urdf.yaml')]) == 0
    out = tmp_path / 'out'
    out.mkdir()
    assert new_config.main([str(xacro), *ARGS, 'last:=0.08', '--output',
                            str(out / 'five.yaml')]) == 0
    assert same_arm(out / 'five.yaml') == same_arm(tmp_path / 'from_urdf.yaml')
    sim = yaml.safe_load((out / 'five.yaml').read_text())['sim']['ros__parameters']
    assert sim['urdf_path'] == str(out / 'five.urdf')      # the expansion, beside the file
    assert load_scenario(str(out / 'five.yaml')).joints == ['j1', 'j2', 'j3', 'j4', 'j5']
    # The argument's default makes another arm: a 0.5 m flange.
    assert new_config.main([str(xacro), *ARGS, '--output', str(out / 'long.yaml')]) == 0
    assert same_arm(out / 'long.yaml') != same_arm(out / 'five.yaml')
    capsys.readouterr()


@pytest.mark.parametrize('argv, message', [
    (['last=0.08'], "error: urdf: 'last=0.08' is not a xacro argument; write name:=value"),
    (['--rate', '5'], 'error: --rate: expected a rate in [10, 1e+06] Hz'),
    (['--rate', '500', '--time-step', '0.002'], 'argument --time-step: not allowed with '
     'argument --rate'),
], ids=['mapping without :=', 'rate too low', 'rate and time step'])
def test_a_bad_source_or_rate_is_one_line(tmp_path, capsys, argv, message):
    xacro = tmp_path / 'five.urdf.xacro'
    xacro.write_text(XACRO.replace('{rods}', rods()))
    parsing = 'not allowed' in message      # argparse's: usage, then the one line
    with pytest.raises(SystemExit) if parsing else contextlib.nullcontext():
        assert new_config.main([str(xacro), *argv, *ARGS, '--output',
                                str(tmp_path / 'x.yaml')]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert message in lines[-1] and (parsing or len(lines) == 1), lines
    assert not (tmp_path / 'x.yaml').exists() and not (tmp_path / 'x.urdf').exists()


def test_rate_sets_time_step_and_the_damping_rule(tmp_path, capsys):
    """--rate 500 is --time-step 0.002: kv_i dt / M_ii within the rule's band at the new dt."""
    urdf = tmp_path / 'five.urdf'
    urdf.write_text(five_joint_urdf())
    files = {}
    for name, argv in (('1000', []), ('500', ['--rate', '500']),
                       ('0.002', ['--time-step', '0.002'])):
        files[name] = tmp_path / f'{name}.yaml'
        assert new_config.main([str(urdf), *ARGS, *argv, '--output', str(files[name])]) == 0
    assert same_arm(files['500']) == same_arm(files['0.002'])
    kv = {}
    for name, dt in (('1000', 0.001), ('500', 0.002)):
        setup = load_scenario(str(files[name]))
        assert setup.dt == dt
        kv[name] = setup.config.kv
        _, ratios = arm_setup.damping_ratios(setup.config.model, kv[name], dt)
        band = arm_setup.KV_STEP_SHARE * np.array([arm_setup.KV_FLOOR, 1.0])
        # kv is written to 3 significant digits: 0.5 % either way.
        assert np.all((ratios >= band[0] / 1.005) & (ratios <= band[1] * 1.005)), ratios
    # Where the step cap binds, half the rate halves kv.
    assert not np.array_equal(kv['500'], kv['1000'])
    capsys.readouterr()


@pytest.mark.dds
def test_the_urdf_is_read_from_robot_description(ros_env, tmp_path, capsys, monkeypatch):
    """Transient local: published before new_config starts, as robot_state_publisher does."""
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    node = rclpy.create_node('robot_state_publisher', context=context)
    try:
        publisher = node.create_publisher(String, topics.ROBOT_DESCRIPTION,
                                          topics.DESCRIPTION_QOS)
        publisher.publish(String(data=five_joint_urdf()))
        output = tmp_path / 'robot.yaml'
        # DDS delivers the kept sample to the late reader; the publisher need not spin.
        assert new_config.main(['topic:/robot_description', *ARGS, '--output',
                                str(output)]) == 0
        assert (tmp_path / 'robot.urdf').read_text() == five_joint_urdf()
        assert load_scenario(str(output)).joints == ['j1', 'j2', 'j3', 'j4', 'j5']
        # Nobody on the topic: one line, after the timeout.
        monkeypatch.setattr(arm_setup, 'TOPIC_TIMEOUT', 0.5)
        assert new_config.main(['topic:/nobody', *ARGS, '--output',
                                str(tmp_path / 'none.yaml')]) == 2
        err = [line for line in capsys.readouterr().err.splitlines()
               if not line.startswith('note: ')]     # PyBullet's, once per process
        assert len(err) == 1 and err[0].startswith(
            'error: urdf: no message on /nobody within 0.5 s (std_msgs/String, transient '
            'local'), err
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
