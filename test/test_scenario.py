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

"""Parameter files as the tools read them: merged as a node merges them, found from anywhere."""

import json
import os
import pathlib
import subprocess
import sys

from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.tools.lib.scenario import find_config, load_regulator, load_scenario
from adaptive_regulator.tools.lib.scenario import load_sections
from conftest import PAPER, reference_run
import pytest
import rclpy
from rclpy.node import Node
import yaml

ROOT = pathlib.Path(__file__).resolve().parent.parent


def write(path, sections):
    path.write_text(yaml.safe_dump({k: {'ros__parameters': v} for k, v in sections.items()}))
    return str(path)


def test_files_merge_as_repeated_params_files_do_for_a_node(tmp_path, ros_env):
    """Wildcards and node sections over two files: load_sections gives what rcl gives a node."""
    first = write(tmp_path / 'a.yaml', {'/**': {'shared': 1.0, 'both': 'wild-a'},
                                        'regulator': {'own': [1.0, 2.0], 'both': 'node-a'}})
    second = write(tmp_path / 'b.yaml', {'/**': {'shared': 2.0, 'both': 'wild-b',
                                                 'late': True},
                                         '/regulator': {'own': [3.0]}})
    args = ['--ros-args', '--params-file', first, '--params-file', second]
    rclpy.init(args=args)
    try:
        node = Node('regulator', automatically_declare_parameters_from_overrides=True)
        seen = {p.name: p.value for p in node._parameters.values()
                if p.name not in ('use_sim_time', 'start_type_description_service')}
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    seen = {k: list(v) if isinstance(v, (list, tuple)) or hasattr(v, 'tolist') else v
            for k, v in seen.items()}
    assert load_sections(first, second)['regulator'] == seen
    assert seen == {'shared': 2.0, 'both': 'node-a', 'own': [3.0], 'late': True}


def test_values_have_the_types_rcl_gives_them(tmp_path):
    path = write(tmp_path / 'c.yaml', {'sim': {'gui': True, 'noise_seed': 3, 'time_step': 0.002,
                                               'joints': ['a', 'b']}})
    assert load_sections(path) == {'sim': {'gui': True, 'noise_seed': 3, 'time_step': 0.002,
                                           'joints': ['a', 'b']}}
    # rcl refuses a mixed list, and so do the tools, with the fix.
    mixed = write(tmp_path / 'd.yaml', {'sim': {'initial_positions': [1, 0.5]}})
    with pytest.raises(ConfigError, match=r"^params_file: .*'initial_positions' mixes integers "
                       r'and doubles.*\(1.0, not 1\)$'):
        load_scenario('config/paper_two_link.yaml', mixed)
    integer = write(tmp_path / 'e.yaml', {'regulator': {'epsilon': 1}})
    with pytest.raises(ConfigError, match=r'^epsilon: expected a double, got 1 \(write 1.0'):
        load_scenario('config/paper_two_link.yaml', integer)


def test_small_floats_are_doubles_and_quoted_numbers_strings(tmp_path):
    """The issue's file: phi_upper [1.0e-9, 1.0e-9] starts a node, so the tools take it too."""
    small = tmp_path / 'small.yaml'
    small.write_text('regulator:\n  ros__parameters:\n    phi_upper: [1.0e-9, 1e-9]\n'
                     '    gamma_dynamic: [1e-9, 1.0e-5]\n    epsilon: 1e-9\n')
    setup = load_scenario('config/paper_two_link.yaml', str(small))
    assert setup.config.phi_box.upper.tolist() == [1e-9, 1e-9]
    assert setup.config.gamma_dynamic.tolist() == [1e-9, 1e-5] and setup.config.epsilon == 1e-9
    # Alone: over the paper's file, rcl would keep its double[] (test_parameter_reading).
    quoted = tmp_path / 'quoted.yaml'
    quoted.write_text('regulator:\n  ros__parameters:\n    phi_upper: ["1e-9", "1e-9"]\n')
    with pytest.raises(ConfigError, match=r"^phi_upper: expected a double\[\], got \['1e-9', "
                       r"'1e-9'\] \(ROS reads a number in quotes as a string: remove the "
                       r'quotes\)$'):
        load_regulator(str(quoted))


def test_the_tools_check_a_section_as_the_node_does(tmp_path):
    """'/**' names the node does not declare are ignored; an empty list is refused."""
    shared = tmp_path / 'shared.yaml'
    shared.write_text('/**:\n  ros__parameters:\n    use_sim_time: true\n    gravity: 0.0\n')
    assert load_scenario('config/paper_two_link.yaml', str(shared)).dt == 0.001
    empty = tmp_path / 'empty.yaml'
    empty.write_text('/regulator:\n  ros__parameters:\n    kp: []\n')
    assert load_sections(str(empty)) == {'regulator': {'kp': None}}
    with pytest.raises(ConfigError, match=f"^kp: an empty list in {empty}, section '/regulator', "
                       'which ROS drops'):
        load_scenario('config/paper_two_link.yaml', str(empty))


def test_shipped_configs_are_found_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = find_config('config/paper_two_link.yaml')
    assert os.path.isabs(path) and os.path.samefile(path, ROOT / PAPER)
    assert find_config('paper_two_link.yaml') == path
    assert load_scenario('config/kuka_iiwa.yaml').config.model.n == 7
    with pytest.raises(ConfigError, match="^params_file: no file 'config/nope.yaml'"):
        find_config('config/nope.yaml')


def test_reference_runs_from_another_folder(tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'adaptive_regulator.tools.commands.reference',
                           'config/paper_two_link.yaml', '--duration', '0.1', '--quiet',
                           '--summary', 'summary.json'], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    # The shipped file was found and run: the summary is the library's run of it.
    summary = json.loads((tmp_path / 'summary.json').read_text())
    library = reference_run(PAPER, duration=0.1)[3]
    assert {key: summary[key] for key in library} == json.loads(json.dumps(library))
    assert summary['samples'] == 101
