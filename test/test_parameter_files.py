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

"""A parameter file is checked in full by both nodes: exit code 2 and one line with the fix."""

import pathlib
import subprocess
import sys

import pytest

PARAMS = str(pathlib.Path(__file__).resolve().parent.parent / 'config' / 'paper_two_link.yaml')
NODES = {'regulator': 'adaptive_regulator.nodes.regulator_node', 'sim': 'sim_bridge.sim_node'}
CASES = {
    'typo': ('{node}:\n  ros__parameters:\n    {typo}: 1.0\n',
             "{typo}: not a parameter of '{node}'; did you mean '{name}'? (in {path}, "
             "section '{node}')"),
    'type': ('{node}:\n  ros__parameters:\n    {name}: 1\n',
             '{name}: expected a double, got 1 in {path}'),
    'empty': ('{node}:\n  ros__parameters:\n    {names}: []\n',
              '{names}: an empty list in {path}, which ROS drops'),
    'unparsable': ('{node}:\n  ros__parameters:\n    kp: [1.0, 2.0\n',
                   "not starting: failed to initialize rcl: Couldn't parse params file: "
                   "'--params-file {path}'"),
}
# A double parameter with a typo of it, and a list of names, per node.
FIELDS = {'regulator': {'name': 'epsilon', 'typo': 'epsilom', 'names': 'joints'},
          'sim': {'name': 'time_step', 'typo': 'time_stepp', 'names': 'joints'}}


@pytest.mark.parametrize('node', NODES)
@pytest.mark.parametrize('case', CASES)
def test_bad_parameter_file_exits_2_with_one_line(ros_env, tmp_path, node, case):
    text, message = CASES[case]
    path = tmp_path / 'bad.yaml'
    fields = {**FIELDS[node], 'node': node, 'path': path}
    path.write_text(text.format(**fields))
    proc = subprocess.run([sys.executable, '-m', NODES[node], '--ros-args', '--params-file',
                           PARAMS, '--params-file', str(path)], capture_output=True, text=True,
                          timeout=60, env=ros_env)
    fatal = [line for line in (proc.stdout + proc.stderr).splitlines() if 'FATAL' in line]
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert len(fatal) == 1 and message.format(**fields) in fatal[0], fatal
    assert 'Traceback' not in proc.stderr
