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

"""Section names are checked as parameter names are: a typo is refused with the closest name."""

import subprocess
import sys

from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.tools.lib.scenario import load_regulator, load_scenario, load_sections
from conftest import PAPER
import pytest

# key: what the tools say of a file with that one section ('' where they take it)
KEYS = {
    'regulator': '',
    '/regulator': '',
    'sim': '',
    'recorder': '',
    'view': '',
    '/**': '',
    '/*': '',
    '/ns/*': '',
    '/ns/regulator': '',
    '/**/sim': '',
    'regulater': "'regulater' is not a node of this suite; did you mean 'regulator'?",
    '/regulater': "'/regulater' is not a node of this suite; did you mean 'regulator'?",
    'ns/regulater': "'ns/regulater' is not a node of this suite; did you mean 'regulator'?",
    '/**/simm': "'/**/simm' is not a node of this suite; did you mean 'sim'?",
    'controller': "'controller' is not a node of this suite; this suite's nodes are "
                  "regulator, sim, recorder, view, and '/**' is every node",
}


def section(key, name='gravity', value='0.0'):
    """Return the text of one section ``key`` setting ``name``."""
    return f'{key}:\n  ros__parameters:\n    {name}: {value}\n'


@pytest.mark.parametrize('key', KEYS)
def test_a_section_key_names_a_node_of_the_suite_or_a_wildcard(tmp_path, key):
    path = tmp_path / 'one.yaml'
    path.write_text('# a comment\n' + section(key))
    if not KEYS[key]:
        assert isinstance(load_sections(str(path)), dict)
        return
    for load in (load_sections, load_regulator, load_scenario):
        with pytest.raises(ConfigError) as err:
            load(PAPER, str(path))
        assert str(err.value) == f'params_file: {path}, line 2: {KEYS[key]}'


@pytest.mark.parametrize('text', [
    '# only a comment\n', section('recorder', 'use_sim_time', 'true'), section('/ns/regulator'),
], ids=['empty', 'recorder only', 'another namespace'])
def test_a_file_that_sets_nothing_for_the_run_is_refused(tmp_path, text):
    """demo, bound and the other tools run /regulator and /sim: a file for neither is a mistake."""
    path = tmp_path / 'idle.yaml'
    path.write_text(text)
    for load in (load_regulator, load_scenario):
        with pytest.raises(ConfigError, match=f'^params_file: {path} sets nothing for regulator '
                           "or sim; give it a 'regulator:' section"):
            load(PAPER, str(path))


def test_a_file_for_one_node_or_every_node_is_taken(tmp_path):
    plant = tmp_path / 'plant.yaml'
    plant.write_text(section('sim', 'time_step', '0.002'))
    shared = tmp_path / 'shared.yaml'
    shared.write_text(section('/**', 'use_sim_time', 'true'))
    assert load_scenario(PAPER, str(plant), str(shared)).dt == 0.002


NODES = {'regulator': 'adaptive_regulator.nodes.regulator_node', 'sim': 'sim_bridge.sim_node'}


def run_node(module, env, *paths):
    """Run a node on parameter files that stop it at start-up; return (code, output)."""
    args = [a for p in paths for a in ('--params-file', str(p))]
    proc = subprocess.run([sys.executable, '-m', module, '--ros-args', *args],
                          capture_output=True, text=True, timeout=60, env=env)
    return proc.returncode, proc.stdout + proc.stderr


@pytest.mark.parametrize('node', NODES)
def test_a_node_refuses_a_section_of_no_node(ros_env, tmp_path, node):
    """The issue's file: 'regulater:' used to be dropped, the controller running on the rest."""
    path = tmp_path / 'typo.yaml'
    path.write_text(section('regulater', 'kp', '[1.0, 1.0]'))
    code, out = run_node(NODES[node], ros_env, PAPER, path)
    fatal = [line for line in out.splitlines() if 'FATAL' in line]
    assert code == 2, out
    assert len(fatal) == 1 and fatal[0].endswith(
        f"not starting: params_file: {path}, line 1: 'regulater' is not a node of this suite; "
        "did you mean 'regulator'?"), fatal
    assert 'Traceback' not in out


def test_a_node_warns_of_a_file_that_sets_nothing_for_it(ros_env, tmp_path):
    """A plant-only file is normal for the controller (it gets every file), so only a warning."""
    plant = tmp_path / 'plant.yaml'
    plant.write_text(section('sim', 'time_step', '0.002'))
    typo = tmp_path / 'stop.yaml'           # stops the node after the files' check
    typo.write_text(section('regulator', 'epsilom', '1.0'))
    code, out = run_node(NODES['regulator'], ros_env, PAPER, plant, typo)
    warnings = [line for line in out.splitlines() if 'WARN' in line]
    assert code == 2, out
    assert [w.split(': ', 1)[1] for w in warnings] == [
        f'{plant} sets nothing for this node (its sections: sim)'], warnings


def test_a_renamed_node_takes_a_section_of_its_own_name(ros_env, tmp_path):
    """-r __node:=arm: the section 'arm:' is the node's, so it is read, not refused."""
    path = tmp_path / 'arm.yaml'
    path.write_text(section('arm', 'epsilom', '1.0'))
    proc = subprocess.run([sys.executable, '-m', NODES['regulator'], '--ros-args', '-r',
                           '__node:=arm', '--params-file', str(path)], capture_output=True,
                          text=True, timeout=60, env=ros_env)
    fatal = [line for line in (proc.stdout + proc.stderr).splitlines() if 'FATAL' in line]
    assert proc.returncode == 2 and len(fatal) == 1, proc.stdout + proc.stderr
    assert "epsilom: not a parameter of 'arm'; did you mean 'epsilon'?" in fatal[0], fatal
