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
The tools read a parameter file as a node does: the same values, types and refusals.

Each case of the table runs through a real rclpy node (rcl's parser, started
with ``--ros-args --params-file``) and through params.files; both must give the
expected result.  A tuned.yaml that ``tune`` writes is read back, exactly, by
load_scenario (montecarlo, demo) and by both nodes.
"""

import math
from typing import NamedTuple

from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.params.files import load_files, node_values, read_table
from adaptive_regulator.tools.commands.tune import tuned_yaml
from adaptive_regulator.tools.lib.scenario import load_scenario, load_sections
from conftest import wait_for
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

PAPER = 'config/paper_two_link.yaml'
NODES = {'regulator': 'adaptive_regulator.nodes.regulator_node', 'sim': 'sim_bridge.sim_node'}


class Refused(NamedTuple):
    """A file rcl refuses; ``fix`` is a fragment of the loader's message."""

    fix: str


def node_file(*lines, key='regulator'):
    """Return the text of a file with one section ``key`` holding ``lines``."""
    return f'{key}:\n  ros__parameters:\n' + ''.join(f'    {line}\n' for line in lines)


def scalar(text):
    """Return a file that gives the regulator 'a: <text>'."""
    return [node_file(f'a: {text}')]


WILD, OWN, ABS = ({'key': key} for key in ('/**', 'regulator', '/regulator'))
# id: (files, the node's full name, what it is given: {name: value} or Refused)
CASES = {
    'double 1.0e-9': (scalar('1.0e-9'), '/regulator', {'a': 1e-9}),
    'double 1e-9 (a string in YAML 1.1)': (scalar('1e-9'), '/regulator', {'a': 1e-9}),
    'double 1e+3': (scalar('1e+3'), '/regulator', {'a': 1000.0}),
    'double .5': (scalar('.5'), '/regulator', {'a': 0.5}),
    'double -0.0': (scalar('-0.0'), '/regulator', {'a': -0.0}),
    'double 1.': (scalar('1.'), '/regulator', {'a': 1.0}),
    'double .inf': (scalar('.inf'), '/regulator', {'a': math.inf}),
    'double -.inf': (scalar('-.inf'), '/regulator', {'a': -math.inf}),
    'double .nan': (scalar('.nan'), '/regulator', {'a': math.nan}),
    'double inf (C spelling)': (scalar('inf'), '/regulator', {'a': math.inf}),
    'double 08 (not octal)': (scalar('08'), '/regulator', {'a': 8.0}),
    'double 0x1p-3 (hex)': (scalar('0x1p-3'), '/regulator', {'a': 0.125}),
    'double beyond int64': (scalar('9223372036854775808'), '/regulator',
                            {'a': 9223372036854775808.0}),
    'string 1e-310 (below the normal doubles)': (scalar('1e-310'), '/regulator',
                                                 {'a': '1e-310'}),
    'string 1e400 (overflow)': (scalar('1e400'), '/regulator', {'a': '1e400'}),
    'integer 3': (scalar('3'), '/regulator', {'a': 3}),
    'integer -7': (scalar('-7'), '/regulator', {'a': -7}),
    'integer 010 (octal)': (scalar('010'), '/regulator', {'a': 8}),
    'integer 0x1F': (scalar('0x1F'), '/regulator', {'a': 31}),
    'string "1e-9"': (scalar('"1e-9"'), '/regulator', {'a': '1e-9'}),
    "string '3'": (scalar("'3'"), '/regulator', {'a': '3'}),
    'string !!str 3': (scalar('!!str 3'), '/regulator', {'a': '3'}),
    'integer !!float 3 (tag ignored)': (scalar('!!float 3'), '/regulator', {'a': 3}),
    'string 1_000': (scalar('1_000'), '/regulator', {'a': '1_000'}),
    'string ~': (scalar('~'), '/regulator', {'a': '~'}),
    'string null': (scalar('null'), '/regulator', {'a': 'null'}),
    'string 12:30 (no sexagesimal)': (scalar('12:30'), '/regulator', {'a': '12:30'}),
    'bool true': (scalar('true'), '/regulator', {'a': True}),
    'bool False': (scalar('False'), '/regulator', {'a': False}),
    'bool yes': (scalar('yes'), '/regulator', {'a': True}),
    'bool y (not in YAML 1.1)': (scalar('y'), '/regulator', {'a': True}),
    'bool Off': (scalar('Off'), '/regulator', {'a': False}),
    'string YeS': (scalar('YeS'), '/regulator', {'a': 'YeS'}),
    'string "true"': (scalar('"true"'), '/regulator', {'a': 'true'}),
    'string empty quoted': (scalar("''"), '/regulator', {'a': ''}),
    'refused: no value': (scalar(''), '/regulator', Refused("'a' has no value")),
    'integer list': (scalar('[1, 2, 3]'), '/regulator', {'a': [1, 2, 3]}),
    'float list': (scalar('[1.0e-9, 1.0e-9]'), '/regulator', {'a': [1e-9, 1e-9]}),
    'float list 1e-9, .5': (scalar('[1e-9, .5, -0.0]'), '/regulator',
                            {'a': [1e-9, 0.5, -0.0]}),
    'refused: mixed list [1, 0.5]': (scalar('[1, 0.5]'), '/regulator',
                                     Refused('with a decimal point (1.0, not 1)')),
    'refused: mixed list [1.0, 2]': (scalar('[1.0, 2]'), '/regulator',
                                     Refused('mixes integers and doubles')),
    'refused: mixed list ["1", 2]': (scalar('["1", 2]'), '/regulator',
                                     Refused('mixes string and integer')),
    'string list': (scalar('["1e-9", "3"]'), '/regulator', {'a': ['1e-9', '3']}),
    'bool list': (scalar('[true, no, y]'), '/regulator', {'a': [True, False, True]}),
    'block list': ([node_file('a:', '  - 1.5', '  - 2.5')], '/regulator', {'a': [1.5, 2.5]}),
    'empty list: no value': (scalar('[]'), '/regulator', {'a': None}),
    'nested namespace': ([node_file('a:', '  b: 1', '  c:', '    d: 2.5', 'e: x')],
                         '/regulator', {'a.b': 1, 'a.c.d': 2.5, 'e': 'x'}),
    'dotted name': ([node_file('a.b: 1.5')], '/regulator', {'a.b': 1.5}),
    'keys stay strings': ([node_file('1: a', 'on: b', 'null: c')], '/regulator',
                          {'1': 'a', 'on': 'b', 'null': 'c'}),
    'wildcard /**': ([node_file('w: 1.0', 'x: 1.0', **WILD) + node_file('x: 2.0', **OWN)],
                     '/regulator', {'w': 1.0, 'x': 2.0}),
    'wildcard after the node section wins': (
        [node_file('x: 2.0', **OWN) + node_file('x: 1.0', **WILD)], '/regulator', {'x': 1.0}),
    'two files in order': ([node_file('x: 1.0', 'y: 1.0'), node_file('x: 2.0', **ABS)],
                           '/regulator', {'x': 2.0, 'y': 1.0}),
    'a later file keeps the first place of a key': (
        [node_file('x: 1.0', **WILD) + node_file('x: 2.0', **ABS),
         node_file('x: 3.0', **OWN) + node_file('x: 4.0', **WILD)],
        '/regulator', {'x': 3.0}),
    'a later file of another type: rclpy takes the integer': (
        [node_file('x: 1'), node_file('x: 1.5')], '/regulator', {'x': 1}),
    'a later file of another type: rclpy takes the double before the list': (
        [node_file('x: 1.5'), node_file('x: [1.0, 2.0]')], '/regulator', {'x': 1.5}),
    'a later file of quoted numbers: rclpy takes the doubles': (
        [node_file('x: [1.0, 2.0]'), node_file('x: ["1e-9", "3"]')], '/regulator',
        {'x': [1.0, 2.0]}),
    'a later empty list keeps the list': (
        [node_file('x: [1.0, 2.0]'), node_file('x: []')], '/regulator', {'x': [1.0, 2.0]}),
    'node namespace by nesting': (
        ['ns:\n  regulator:\n    ros__parameters:\n      x: 1\n'
         '  sim:\n    ros__parameters:\n      y: 2\n'], '/ns/regulator', {'x': 1}),
    'node namespace not given to /regulator': (
        ['ns:\n  regulator:\n    ros__parameters:\n      x: 1\n'], '/regulator', {}),
    'node namespace in the key': ([node_file('x: 1', key='/ns/regulator')], '/ns/regulator',
                                  {'x': 1}),
    'wildcards /* and /**/regulator': (
        [node_file('x: 1', key='/*') + node_file('y: 1', key='/ns/*')
         + node_file('z: 1', key='/**/regulator')], '/ns/regulator', {'y': 1, 'z': 1}),
    'refused: alias': ([node_file('x: &v 1.0', 'y: *v')], '/regulator',
                       Refused('write the value out')),
    'refused: node name starts with a digit': ([node_file('x: 1', key='1reg')],
                                               '/regulator', Refused('starts with a number')),
    'refused: node name with a dash': ([node_file('x: 1', key='re-g')], '/regulator',
                                       Refused('characters other than letters')),
    'refused: repeated slash': ([node_file('x: 1', key='//regulator')], '/regulator',
                                Refused('repeated forward slash')),
    'refused: no ros__parameters': (['regulator:\n  x: 1\n'], '/regulator',
                                    Refused("outside a 'ros__parameters' mapping")),
    'refused: empty ros__parameters': (['regulator:\n  ros__parameters:\n'], '/regulator',
                                       Refused("outside a 'ros__parameters' mapping")),
    'refused: a value after an empty mapping': (
        [node_file('a: {}', 'b: 1')], '/regulator', Refused('outside')),
    'refused: not YAML': ([node_file('kp: [1.0, 2.0')], '/regulator', Refused('not YAML')),
    'empty file': ([''], '/regulator', {}),
}


def typed(value):
    """Return ``value`` with its type spelled out; floats by their bits (-0.0, nan)."""
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):     # array.array too
        return [typed(v) for v in value]
    if isinstance(value, dict):
        return {k: typed(v) for k, v in value.items()}
    if isinstance(value, float):
        return 'double', 'nan' if math.isnan(value) else value.hex()
    return type(value).__name__, value


def write(tmp_path, texts):
    """Write the files of a case; return their paths."""
    paths = [tmp_path / f'{i}.yaml' for i in range(len(texts))]
    for path, text in zip(paths, texts):
        path.write_text(text)
    return [str(p) for p in paths]


def given_to_a_node(paths, full_name):
    """Return {name: value} that rcl gives a node started with ``--params-file paths``."""
    namespace, _, name = full_name.rpartition('/')
    context = Context()
    args = ['--ros-args'] + [arg for path in paths for arg in ('--params-file', path)]
    try:
        rclpy.init(args=args, context=context)
    except Exception as err:        # rclpy's RCLError: rcl refused a file
        return Refused(str(err))
    try:
        node = Node(name, namespace=namespace or '/', context=context, enable_rosout=False,
                    start_parameter_services=False)
        values = {k: p.value for k, p in node._parameter_overrides.items()}
        node.destroy_node()
        return values
    finally:
        rclpy.shutdown(context=context)


def read_by_the_loader(paths, full_name):
    """Return {name: value} that params.files gives the node, or Refused with its message."""
    try:
        values = node_values(read_table(*paths), full_name)
    except ConfigError as err:
        assert err.parameter == 'params_file' and len(str(err).splitlines()) == 1
        return Refused(err.reason)
    name = full_name.lstrip('/')
    if name in load_files(*paths):          # the named nodes, as load_sections returns them
        assert typed(load_files(*paths)[name]) == typed(values)
    return values


@pytest.mark.parametrize('case', CASES)
def test_the_loader_reads_as_a_node(ros_env, tmp_path, case):
    texts, full_name, expected = CASES[case]
    paths = write(tmp_path, texts)
    node, loader = given_to_a_node(paths, full_name), read_by_the_loader(paths, full_name)
    if isinstance(expected, Refused):
        assert isinstance(node, Refused), node
        assert isinstance(loader, Refused), loader
        assert expected.fix in loader.fix, loader.fix
    else:
        assert typed(node) == typed(expected)
        assert typed(loader) == typed(expected)


# Gains as tune finds them (6 significant digits), with the smallest Gammas it writes.
GAINS = {'kp': [120.0, 80.0], 'kv': [1.0, 1.0], 'epsilon': 1e-5,
         'gamma_dynamic': [1e-9, 2.5e-7], 'gamma_kinematic': [1.0e-5, 3.14159e-9]}


def tuned_file(tmp_path):
    """Write the tuned.yaml that tune writes for the paper's file and GAINS; return its path."""
    path = tmp_path / 'tuned.yaml'
    path.write_text(tuned_yaml([PAPER], GAINS, ['tuned for test_parameter_reading']))
    return str(path)


def test_a_tuned_file_is_read_exactly_by_montecarlo_and_demo(tmp_path):
    """load_scenario, what montecarlo and demo read files with: the gains to the last bit."""
    path = tuned_file(tmp_path)
    config = load_scenario(path).config
    assert config.epsilon == GAINS['epsilon']
    assert config.kp.tolist() == GAINS['kp'] and config.kv.tolist() == GAINS['kv']
    assert config.gamma_dynamic.tolist() == GAINS['gamma_dynamic']
    assert config.gamma_kinematic.tolist() == GAINS['gamma_kinematic']
    tuned, paper = load_sections(path), load_sections(PAPER)
    assert typed(tuned) == typed({'regulator': {**paper['regulator'], **GAINS},
                                  'sim': paper['sim']})


@pytest.mark.parametrize('extra, node, name, value', [
    ('/regulator:\n  ros__parameters:\n    kp: [1.0, 2.0]\n', 'regulator', 'kp', GAINS['kp']),
    ('sim:\n  ros__parameters:\n    pose_frame_id: "y"\n', 'sim', 'pose_frame_id', 'y'),
], ids=['a later /regulator section overrides the tuned gains', "the string 'y' turns bool"])
def test_a_tuned_file_keeps_what_its_inputs_give_the_nodes(tmp_path, extra, node, name, value):
    """tuned.yaml gives the nodes the tuned gains and the inputs' other values, unchanged."""
    more = tmp_path / 'more.yaml'
    more.write_text(extra)
    path = tmp_path / 'tuned.yaml'
    path.write_text(tuned_yaml([PAPER, str(more)], GAINS, []))
    assert typed(load_sections(str(path))[node][name]) == typed(value)


def held_by(reader, executor, node, names, procs):
    """Return {name: value} that ``node`` holds, asked over its parameter services."""
    client = AsyncParameterClient(reader, node)
    wait_for(lambda: client.services_are_ready() or any(p.poll() is not None for p in procs),
             60, what=f"the parameter services of '{node}'")
    exited = [p for p in procs if p.poll() is not None]
    assert not exited, exited[0].stdout.read()
    future = client.get_parameters(names)
    executor.spin_until_future_complete(future, timeout_sec=30)
    return {n: parameter_value_to_python(v) for n, v in zip(names, future.result().values)}


@pytest.mark.dds
def test_both_nodes_start_on_a_tuned_file_with_its_values(processes, tmp_path):
    """The controller and the plant, started on tuned.yaml, hold exactly its values."""
    path = tuned_file(tmp_path)
    expected = load_sections(path)
    procs = [processes.python('-m', NODES[node], '--ros-args', '--params-file', path)
             for node in expected]
    context = Context()
    rclpy.init(context=context)
    reader = rclpy.create_node('reader', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(reader)
    try:
        for node, values in expected.items():
            held = held_by(reader, executor, node, list(values), procs)
            assert typed(held) == typed(values), node
    finally:
        executor.shutdown()
        reader.destroy_node()
        rclpy.try_shutdown(context=context)
