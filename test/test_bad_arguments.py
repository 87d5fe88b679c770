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
Every command checks its arguments before it starts anything (docs/commands.md).

Each console script is run in-process with its bad values: exit code 2, one line on
stderr that names the flag, no traceback, no run folder.  A check that fails to
refuse starts the command, which then fails the test (a run folder, another code).
A few run as the installed scripts too, and the nodes' --help starts no node.
"""

import importlib.metadata
import os
import subprocess
import sys

from adaptive_regulator.nodes import recorder, regulator_node
import pytest
import rclpy
from sim_bridge import sim_node

PAPER = 'config/paper_two_link.yaml'
IIWA = 'pybullet_data/kuka_iiwa/model.urdf'
BUDGET = [PAPER, '--plants', '2', '--holdout', '2', '--trials', '1']
# (command, arguments, what the line names); TMP is replaced by the test's folder, which
# exists, and the node executables get their program name as ROS passes it.
CASES = [
    ('reference', [PAPER, '--duration', '-1'], '--duration'),
    ('reference', [PAPER, '--duration', '0'], '--duration'),
    ('reference', [PAPER, '--duration', 'nan'], '--duration'),
    ('reference', [PAPER, '--summary', 'nowhere/s.json'], '--summary'),
    ('demo', ['--duration', '-1'], '--duration'),
    ('demo', ['--duration', '0'], '--duration'),
    ('demo', ['--rate', '0'], '--rate'),
    ('demo', ['--domain-id', '300'], '--domain-id'),
    ('demo', ['--view', '99999'], '--view'),
    ('view', ['--port', '99999'], '--port'),
    ('view', ['--port', '-1'], '--port'),
    ('analyze', ['bag', PAPER, '--plot', 'nowhere/p.png'], '--plot'),
    ('bag_recover', ['bag', '-o', 'TMP'], '--output'),
    ('compare', ['--duration', '-1'], '--duration'),
    ('montecarlo', ['--plants', '0'], '--plants'),
    ('montecarlo', ['--chunk', '0'], '--chunk'),
    ('montecarlo', ['--workers', '0'], '--workers'),
    ('montecarlo', ['--seed', '-1'], '--seed'),
    ('montecarlo', ['--duration', 'inf'], '--duration'),
    ('montecarlo', ['--setpoint', '1', 'nan'], '--setpoint'),
    ('tune', [*BUDGET, '--trials', '0'], '--trials'),
    ('tune', [*BUDGET, '--plants', '-3'], '--plants'),
    ('tune', [*BUDGET, '--timeout', '0'], '--timeout'),
    ('tune', [*BUDGET, '--duration', '0.5'], '--duration'),
    ('verdict', [*BUDGET, '--holdout', '0'], '--holdout'),
    ('verdict', [*BUDGET, '--candidates', 'nowhere.json'], '--candidates'),
    ('bound', [], 'params'),
    ('new_config', [IIWA, '--tip', 'lbr_iiwa_link_7', '--time-step', '-1'], '--time-step'),
    ('new_config', [IIWA, '--tip', 'lbr_iiwa_link_7', '--gravity', '-9.81'], '--gravity'),
    ('new_config', [IIWA, '--tip', 'lbr_iiwa_link_7', '--tool', '0', '0', 'x'], '--tool'),
    ('new_config', [IIWA, '--tip', 'lbr_iiwa_link_7', '--output', 'nowhere/a.yaml'],
     '--output'),
    ('new_config', [IIWA, '--tip', 'no_such_link'], '--tip'),
    ('new_config', [IIWA], '--tip'),
    ('lifecycle', ['/regulator', 'set'], 'transition'),
    ('record', ['record', '/x', '--commit-period', '0'], '--commit-period'),
    ('record', ['record', '/x', '--wait', '-1'], '--wait'),
    ('record', ['record', '/x', '-o', 'TMP'], '--output'),
    ('bench', ['--seconds', '0'], '--seconds'),
    ('bench', ['--domain-id', '-1'], '--domain-id'),
    ('soak', ['--rates', '0'], '--rates'),
    ('soak', ['--realtime-seconds', '-1'], '--realtime-seconds'),
    ('controller', ['controller', '--params-file', 'x.yaml'], '--params-file'),
    ('sim', ['sim', '--gui'], '--gui'),
]


def scripts():
    """Return the console scripts of the package: name -> entry point."""
    return {ep.name: ep for ep in importlib.metadata.entry_points(group='console_scripts')
            if ep.dist is not None and ep.dist.name.replace('-', '_') == 'adaptive_regulator'}


def test_every_console_script_has_a_bad_value_in_the_table():
    assert {name for name, _, _ in CASES} == set(scripts())


@pytest.mark.parametrize('name, argv, flag', CASES,
                         ids=[f'{c[0]} {" ".join(c[1][-2:])}' for c in CASES])
def test_a_bad_value_is_one_line_naming_it_and_exit_2(name, argv, flag, tmp_path, monkeypatch,
                                                      capsys):
    runs = tmp_path / 'runs'
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(runs))
    argv = [str(tmp_path) if a == 'TMP' else a for a in argv]
    main = scripts()[name].load()
    try:
        code = main(argv)
    except SystemExit as stop:
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('error: ') and flag in lines[0], err
    assert 'Traceback' not in err
    assert not runs.exists() or not list(runs.iterdir()), 'a refused argument left a run folder'


def installed(name):
    """Return the path of console script ``name`` next to this Python."""
    return os.path.join(os.path.dirname(sys.executable), name)


@pytest.mark.parametrize('argv', [['demo', '--duration', '-1'], ['view', '--port', '99999'],
                                  ['controller', '--params-file', 'x.yaml']])
def test_the_installed_script_gives_the_one_line_and_starts_nothing(argv, tmp_path):
    env = dict(os.environ, ADAPTIVE_REGULATOR_RUNS=str(tmp_path / 'runs'))
    done = subprocess.run([installed(argv[0]), *argv[1:]], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=120)
    assert done.returncode == 2
    # pybullet prints its build time when imported: not a line of the command's.
    lines = [line for line in done.stderr.splitlines()
             if not line.startswith('pybullet build time')]
    assert len(lines) == 1 and lines[0].startswith(f'error: {argv[0]}: '), done.stderr
    assert argv[1] in lines[0]
    assert not (tmp_path / 'runs').exists()


@pytest.mark.parametrize('main, prog', [(regulator_node.main, 'controller'),
                                        (sim_node.main, 'sim')])
@pytest.mark.parametrize('flag', ['--help', '-h'])
def test_a_node_help_prints_its_usage_and_starts_no_node(main, prog, flag, monkeypatch,
                                                         capsys):
    def refuse(*_, **__):
        raise AssertionError('--help started rclpy')
    monkeypatch.setattr(rclpy, 'init', refuse)
    assert main([prog, flag]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f'usage: {prog} ') and 'docs/parameters.md' in out
    assert not rclpy.ok()


def test_the_recorder_help_points_to_the_parameters_page(monkeypatch, capsys):
    monkeypatch.setattr(rclpy, 'init', lambda *_, **__: pytest.fail('--help started rclpy'))
    with pytest.raises(SystemExit) as stop:
        recorder.main(['record', '--help'])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith('usage: record ') and 'docs/parameters.md' in out


def test_the_arguments_after_ros_args_are_left_to_ros(monkeypatch):
    """Only what comes before --ros-args is the node's own: no usage, no refusal there."""
    monkeypatch.setattr('adaptive_regulator.nodes.regulator_node.spin_node',
                        lambda *_: 'spun')
    assert regulator_node.main(['controller', '--ros-args', '-p', 'autostart:=false']) == \
        'spun'
