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

"""The launch file starts what setup.py installs, on shipped parameters, and records the loop."""

import ast
import importlib
import importlib.util
import io
import pathlib
import sys
import types

from adaptive_regulator.nodes import topics
from adaptive_regulator.params.schema import PLANT_PARAMS, resolve
from adaptive_regulator.tools.lib.scenario import load_sections
import pytest
from sim_bridge.arm_urdf import robot_description, root_link
import yaml
import yourdfpy

ROOT = pathlib.Path(__file__).resolve().parent.parent
LAUNCH_FILE = ROOT / 'launch' / 'regulation.launch.py'
PACKAGE = 'adaptive_regulator'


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


class Recorded:
    """Stands in for a launch class: keeps what it was built with."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs

    def __eq__(self, other):
        return (type(self), self.args, self.kwargs) == (type(other), other.args, other.kwargs)


class PackageNotFoundError(KeyError):
    """Stands in for ament_index_python's."""


def stub_launch(monkeypatch, installed=(PACKAGE,)):
    """Put stand-ins for launch, launch_ros and ament_index_python into sys.modules."""
    classes = {}
    names = {'launch': ['LaunchDescription'],
             'launch.actions': ['DeclareLaunchArgument', 'ExecuteProcess', 'LogInfo',
                                'OpaqueFunction', 'SetEnvironmentVariable'],
             'launch.conditions': ['IfCondition', 'UnlessCondition'],
             'launch.substitutions': ['EnvironmentVariable', 'LaunchConfiguration'],
             'launch_ros.actions': ['Node']}
    for module_name, members in names.items():
        module = types.ModuleType(module_name)
        for member in members:
            classes[member] = type(member, (Recorded,), {})
            setattr(module, member, classes[member])
        monkeypatch.setitem(sys.modules, module_name, module)
    for package in ('launch_ros', 'ament_index_python'):
        monkeypatch.setitem(sys.modules, package, types.ModuleType(package))
    packages = types.ModuleType('ament_index_python.packages')

    def share(package):
        if package not in installed:
            raise PackageNotFoundError(package)
        return str(ROOT)
    packages.get_package_share_directory = share
    packages.PackageNotFoundError = PackageNotFoundError
    monkeypatch.setitem(sys.modules, 'ament_index_python.packages', packages)
    return classes


def test_description_starts_installed_nodes_on_the_shipped_parameters(monkeypatch):
    """Run generate_launch_description against stand-ins: what it would start, and how."""
    classes = stub_launch(monkeypatch)
    description = load_launch_file().generate_launch_description()
    actions = description.args[0]
    scripts = console_scripts()
    nodes = [a for a in actions if isinstance(a, classes['Node'])]
    arguments = {a.args[0]: a.kwargs for a in actions
                 if isinstance(a, classes['DeclareLaunchArgument'])}
    params = yaml.safe_load(pathlib.Path(arguments['params_file']['default_value']).read_text())
    assert sorted(n.kwargs['executable'] for n in nodes) == ['controller', 'controller', 'sim']
    for node in nodes:
        module, function = scripts[node.kwargs['executable']].split(':')
        assert callable(getattr(importlib.import_module(module), function))
        assert node.kwargs['package'] == 'adaptive_regulator'
        assert node.kwargs['parameters'][0] == classes['LaunchConfiguration']('params_file')
        assert 'ros__parameters' in params[node.kwargs['name']]
    # One controller: the file's state_rate, or with record:=true a record per update.
    recording = classes['LaunchConfiguration']('record')
    variants = [(n.kwargs.get('condition'), n.kwargs['parameters'][1:]) for n in nodes
                if n.kwargs['executable'] == 'controller']
    assert variants == [(classes['UnlessCondition'](recording), []),
                        (classes['IfCondition'](recording), [{'state_rate': 0.0}])]
    # The recorder takes every topic the two nodes publish.
    controller = next(n.kwargs['name'] for n in nodes if n.kwargs['executable'] == 'controller')
    record = next(a for a in actions if isinstance(a, classes['ExecuteProcess']))
    assert record.kwargs['cmd'][:5] == ['ros2', 'bag', 'record', '-o',
                                        classes['LaunchConfiguration']('bag')]
    assert sorted(record.kwargs['cmd'][5:]) == sorted([
        topics.JOINT_STATES, topics.POSE, topics.COMMANDS, topics.CLOCK, topics.DIAGNOSTICS,
        f'/{controller}/state', f'/{controller}/markers', topics.PLANT_MARKERS,
        topics.ROBOT_DESCRIPTION])
    # RViz on request, with the view that setup.py installs.
    rviz = [a for a in actions if isinstance(a, classes['ExecuteProcess'])][1]
    assert rviz.kwargs['condition'] == classes['IfCondition'](
        classes['LaunchConfiguration']('rviz'))
    view = pathlib.Path(rviz.kwargs['cmd'][2])
    assert rviz.kwargs['cmd'][:2] == ['rviz2', '-d'] and view.is_file()
    assert "glob('config/*.rviz')" in (ROOT / 'setup.py').read_text()
    shown = yaml.safe_load(view.read_text())['Visualization Manager']['Displays']
    assert {d['Topic']['Value'] for d in shown if 'Topic' in d} == {
        f'/{controller}/markers', topics.PLANT_MARKERS}
    # Discovery stays on this machine unless the environment or the argument says otherwise.
    env = next(a for a in actions if isinstance(a, classes['SetEnvironmentVariable']))
    assert env.args == ('ROS_AUTOMATIC_DISCOVERY_RANGE',
                        classes['LaunchConfiguration']('discovery_range'))
    assert arguments['discovery_range']['default_value'] == classes['EnvironmentVariable'](
        'ROS_AUTOMATIC_DISCOVERY_RANGE', default_value='LOCALHOST')


def test_generate_launch_description(monkeypatch):
    """Full ROS installs only: the description builds, with this tree as the share directory."""
    pytest.importorskip('launch_ros')  # first: ../launch/ alone imports as a namespace package
    import launch
    from ament_index_python import packages
    monkeypatch.setattr(packages, 'get_package_share_directory', lambda package: str(ROOT))
    description = load_launch_file().generate_launch_description()
    assert isinstance(description, launch.LaunchDescription)
    arguments = {arg.name: arg for arg in description.get_launch_arguments()}
    assert sorted(arguments) == ['bag', 'discovery_range', 'params_file', 'record', 'rviz',
                                 'use_sim']


def test_use_sim_false_starts_the_controller_and_the_recorder_without_the_plant(monkeypatch):
    """For a robot: the plant, and the /tf made from its URDF, only while use_sim is true."""
    classes = stub_launch(monkeypatch)
    actions = load_launch_file().generate_launch_description().args[0]
    arguments = {a.args[0]: a.kwargs for a in actions
                 if isinstance(a, classes['DeclareLaunchArgument'])}
    assert arguments['use_sim']['default_value'] == 'true'
    simulated = classes['IfCondition'](classes['LaunchConfiguration']('use_sim'))
    started = [(a.kwargs.get('executable', type(a).__name__), a.kwargs.get('condition'))
               for a in actions if isinstance(a, (classes['Node'], classes['OpaqueFunction']))]
    assert [c for name, c in started if name in ('sim', 'OpaqueFunction')] == [simulated] * 2
    # The controller (either variant) and the recorder do not depend on it.
    controllers = [c for name, c in started if name == 'controller']
    assert len(controllers) == 2 and simulated not in controllers
    recording = classes['IfCondition'](classes['LaunchConfiguration']('record'))
    record = next(a for a in actions if isinstance(a, classes['ExecuteProcess']))
    assert record.kwargs['condition'] == recording


@pytest.mark.parametrize('params', ['config/paper_two_link.yaml', 'config/kuka_iiwa.yaml'])
def test_robot_state_publisher_gets_the_plants_urdf_when_installed(monkeypatch, params):
    """robot_state_publisher: the URDF the plant publishes, its root link in the task frame."""
    classes = stub_launch(monkeypatch, installed=(PACKAGE, 'robot_state_publisher'))
    module = load_launch_file()
    opaque = next(a for a in module.generate_launch_description().args[0]
                  if isinstance(a, classes['OpaqueFunction']))
    context = types.SimpleNamespace(launch_configurations={'params_file': str(ROOT / params)})
    rsp, static = opaque.kwargs['function'](context)
    values = resolve(PLANT_PARAMS, load_sections(str(ROOT / params))['sim'], 'sim')
    description = rsp.kwargs['parameters'][0]['robot_description']
    assert rsp.kwargs['executable'] == 'robot_state_publisher'
    assert description == robot_description(values)
    robot = yourdfpy.URDF.load(io.StringIO(description), load_meshes=False,
                               build_scene_graph=False, load_collision_meshes=False).robot
    movable = [j.name for j in robot.joints if j.type != 'fixed']
    if not values['urdf_path']:
        assert movable == values['joints']
    args = static.kwargs['arguments']
    assert args[:4] == ['--frame-id', 'world', '--child-frame-id', root_link(values)]
    assert root_link(values) not in {j.child for j in robot.joints}


def test_without_robot_state_publisher_the_launch_says_so(monkeypatch):
    classes = stub_launch(monkeypatch)
    module = load_launch_file()
    opaque = next(a for a in module.generate_launch_description().args[0]
                  if isinstance(a, classes['OpaqueFunction']))
    context = types.SimpleNamespace(launch_configurations={
        'params_file': str(ROOT / 'config/paper_two_link.yaml')})
    [log] = opaque.kwargs['function'](context)
    assert isinstance(log, classes['LogInfo']) and 'not installed' in log.kwargs['msg']
