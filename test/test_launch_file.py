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

"""The launch file names what setup.py installs, existing parameter sections and the topics."""

import ast
import importlib.util
import pathlib

from adaptive_regulator import topics
import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parent.parent
LAUNCH_FILE = ROOT / 'launch' / 'regulation.launch.py'


def load_launch_file():
    spec = importlib.util.spec_from_file_location('regulation_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def console_scripts():
    """Return {name: target} of setup.py's console_scripts, read without running setup.py."""
    call = next(node for node in ast.walk(ast.parse((ROOT / 'setup.py').read_text()))
                if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'setup')
    entry_points = ast.literal_eval(next(k.value for k in call.keywords
                                         if k.arg == 'entry_points'))
    return dict(line.replace(' ', '').split('=') for line in entry_points['console_scripts'])


def test_names_installed_executables_and_parameter_sections():
    launch = load_launch_file()
    scripts = console_scripts()
    assert launch.PACKAGE == 'adaptive_regulator'
    assert launch.DEFAULT_PARAMS.startswith('config/')
    params = yaml.safe_load((ROOT / launch.DEFAULT_PARAMS).read_text())
    for executable, name in launch.NODES:
        assert executable in scripts, f'{executable} is not a console script'
        assert 'ros__parameters' in params[name], f'{name}: no section in {launch.DEFAULT_PARAMS}'
    assert scripts['controller'] == 'adaptive_regulator.controller_node:main'
    assert scripts['sim'] == 'sim_bridge.sim_node:main'


def test_records_the_loop_topics():
    launch = load_launch_file()
    node_names = dict(launch.NODES)
    assert sorted(launch.RECORDED_TOPICS) == sorted([
        topics.JOINT_STATES, topics.POSE, topics.COMMANDS, topics.CLOCK, topics.DIAGNOSTICS,
        f'/{node_names["controller"]}/state'])
    assert launch.DISCOVERY_RANGE == 'LOCALHOST'


def test_generate_launch_description(monkeypatch):
    """Full ROS installs only: the description builds, with this tree as the share directory."""
    pytest.importorskip('launch_ros')  # first: ../launch/ alone imports as a namespace package
    import launch
    from ament_index_python import packages
    monkeypatch.setattr(packages, 'get_package_share_directory', lambda package: str(ROOT))
    description = load_launch_file().generate_launch_description()
    assert isinstance(description, launch.LaunchDescription)
    arguments = {arg.name: arg for arg in description.get_launch_arguments()}
    assert sorted(arguments) == ['bag', 'discovery_range', 'params_file', 'record']
