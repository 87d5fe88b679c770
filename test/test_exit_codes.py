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

"""One exit code per kind of failure, in every command: 2 for a bad input, 1 for a failed run."""

import importlib.metadata

from adaptive_regulator.tools.commands import (analyze, bag_recover, bound, compare, demo,
                                               montecarlo, new_config, reference, tune,
                                               verdict, view)
import pytest
import yaml

MISSING = 'nowhere/missing.yaml'
# A bad input of each command: a parameter file that does not exist.
BAD_INPUT = {
    'reference': (reference, [MISSING]),
    'demo': (demo, ['--config', MISSING]),
    'montecarlo': (montecarlo, [MISSING, '--plants', '2']),
    'tune': (tune, [MISSING, '--plants', '2', '--holdout', '2', '--trials', '1']),
    'verdict': (verdict, [MISSING, '--plants', '2', '--holdout', '2', '--trials', '1']),
    'bound': (bound, [MISSING]),
    'analyze': (analyze, ['nowhere/bag', 'config/paper_two_link.yaml']),
    'view': (view, ['--config', MISSING]),
    'new_config': (new_config, ['nowhere/arm.urdf', '--tip', 'tool']),
}


@pytest.mark.parametrize('name', sorted(BAD_INPUT))
def test_a_bad_input_exits_2_with_one_line_naming_the_cause(name, tmp_path, monkeypatch,
                                                            capsys):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    module, argv = BAD_INPUT[name]
    assert module.main(argv) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith('error:')]
    assert len(err) == 1, err
    assert 'nowhere' in err[0]
    assert not list(tmp_path.iterdir()), 'a refused input left a run folder'


def test_every_user_command_is_in_the_table_or_tested_below():
    """A new console script must declare its exit codes here."""
    scripts = {e.name for e in importlib.metadata.entry_points(group='console_scripts')
               if e.value.startswith('adaptive_regulator.tools.commands.')}
    elsewhere = {'bag_recover', 'compare', 'lifecycle'}    # below, and in test_lifecycle.py
    assert scripts == set(BAD_INPUT) | elsewhere


def test_bag_recover_of_a_folder_that_is_no_bag_exits_2(tmp_path, capsys):
    assert bag_recover.main([str(tmp_path / 'nothing')]) == 2
    assert capsys.readouterr().err.startswith('error: ')


def test_compare_with_a_config_folder_that_does_not_exist_exits_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    assert compare.main(['--config-dir', str(tmp_path / 'none'), '--duration', '0.1']) == 2
    assert capsys.readouterr().err.startswith('error: ')


def test_a_failed_run_exits_1(tmp_path, monkeypatch, capsys):
    """bound: the bound over the limits; tune: no candidate fits (a search that ran)."""
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    tight = tmp_path / 'tight.yaml'
    tight.write_text(yaml.safe_dump({'regulator': {'ros__parameters': {
        'effort_limits': [1.5, 1.5]}}}))
    assert bound.main(['config/paper_two_link.yaml', str(tight)]) == 1
    assert tune.main(['config/paper_two_link.yaml', str(tight), '--plants', '2', '--holdout',
                      '2', '--duration', '2', '--trials', '2']) == 1
    assert 'error: effort_limits: no candidate fits' in capsys.readouterr().err
