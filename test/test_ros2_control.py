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

"""Each shipped arm has a ros2_control controllers file that matches its parameter file."""

import pathlib

from adaptive_regulator.nodes import topics
from adaptive_regulator.params.schema import PLANT_PARAMS, resolve
from adaptive_regulator.tools.lib.scenario import load_sections
import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parent.parent
# The shipped configs that name an arm's joints (the others are overrides over one of them).
ARMS = sorted(p.stem for p in (ROOT / 'config').glob('*.yaml')
              if 'joints' in load_sections(str(p)).get('regulator', {}))


def test_every_arm_and_only_an_arm_has_a_controllers_file():
    assert ARMS == ['franka_panda', 'kuka_iiwa', 'paper_two_link']
    assert sorted(p.name for p in (ROOT / 'config' / 'ros2_control').iterdir()) == [
        f'{arm}_controllers.yaml' for arm in ARMS]
    assert "glob('config/ros2_control/*.yaml')" in (ROOT / 'setup.py').read_text()


@pytest.mark.parametrize('arm', ARMS)
def test_the_controllers_file_matches_the_arm(arm):
    """The effort controller on the topic the controller publishes, at the plant's rate."""
    sections = load_sections(str(ROOT / 'config' / f'{arm}.yaml'))
    joints = sections['regulator']['joints']
    time_step = resolve(PLANT_PARAMS, sections['sim'], 'sim')['time_step']
    control = yaml.safe_load((ROOT / 'config' / 'ros2_control' / f'{arm}_controllers.yaml')
                             .read_text())
    manager = control['controller_manager']['ros__parameters']
    assert manager['update_rate'] == round(1.0 / time_step)
    assert manager['joint_state_broadcaster']['type'] == \
        'joint_state_broadcaster/JointStateBroadcaster'
    # The controller's command topic is /<name>/commands: the name is effort_controller.
    assert topics.COMMANDS == '/effort_controller/commands'
    assert manager['effort_controller']['type'] == \
        'forward_command_controller/ForwardCommandController'
    effort = control['effort_controller']['ros__parameters']
    assert effort == {'joints': joints, 'interface_name': 'effort'}
    broadcaster = control['joint_state_broadcaster']['ros__parameters']
    assert broadcaster['joints'] == joints
    assert {'position', 'velocity'} <= set(broadcaster['interfaces'])
