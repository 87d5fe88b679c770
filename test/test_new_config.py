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
`new_config` on an arm no config ships: the file it writes passes bound, tune and the demo.

The arm is conftest.five_joint_urdf, written by the test with its own lengths and
masses; the refusals each give one line and write nothing.
"""

import json
import os

from adaptive_regulator.core.bounds import torque_bound_per_joint
from adaptive_regulator.tools.commands import bound, demo, new_config, tune
from adaptive_regulator.tools.lib.run_figures import summarize
from adaptive_regulator.tools.lib.scenario import load_scenario
from conftest import five_joint_urdf, scenario_loop
import numpy as np
import pytest
import yaml


@pytest.fixture(scope='module')
def written(tmp_path_factory):
    """Return (URDF, the file new_config wrote, what it printed) for the five-joint arm."""
    folder = tmp_path_factory.mktemp('new_arm')
    urdf = folder / 'five.urdf'
    urdf.write_text(five_joint_urdf())
    output = folder / 'five.yaml'
    assert new_config.main([str(urdf), '--tip', 'flange', '--tool', '0', '0', '0.05',
                            '--output', str(output)]) == 0
    return urdf, output


def test_the_file_holds_the_urdf_with_the_truth_inside_its_boxes(written):
    setup = load_scenario(str(written[1]))
    config, model = setup.config, setup.config.model
    assert setup.joints == ['j1', 'j2', 'j3', 'j4', 'j5']
    assert model.phi_j_names == ('j3.z', 'j4.z', 'j5.z', 'flange_joint.z', 'tool.z')
    np.testing.assert_allclose(model.phi_j_values(), [0.45, 0.38, 0.12, 0.08, 0.05])
    assert config.phi_j_box.contains(model.phi_j_values())
    assert config.phi_box.contains(model.phi_values())
    np.testing.assert_allclose(setup.estimates.phi_j_hat, 1.2 * model.phi_j_values())
    np.testing.assert_array_equal(config.effort_limits, [120, 120, 60, 15, 15])
    assert np.all(torque_bound_per_joint(config) <= config.effort_limits)
    # The setpoint is the arm's own tip at a pose away from the start.
    q0 = yaml.safe_load(written[1].read_text())['sim']['ros__parameters']['initial_positions']
    assert np.linalg.norm(config.setpoint - model.forward_kinematics(
        np.array(q0), model.phi_j_values())) > 0.05


def test_bound_accepts_it_and_its_own_gains_settle_the_arm(written, capsys):
    assert bound.main([str(written[1])]) == 0
    assert 'the bound fits every effort limit' in capsys.readouterr().out
    config = load_scenario(str(written[1])).config
    summary = summarize(scenario_loop(str(written[1]), duration=6.0), config)
    assert summary['final_error_norm'] < 1e-3 < summary['initial_error_norm']
    assert summary['effort_within_bound'] and summary['estimates_in_bounds']


def test_tune_runs_on_it_and_writes_a_file_the_tools_read(written, tmp_path, monkeypatch):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    assert tune.main([str(written[1]), '--plants', '4', '--holdout', '4', '--duration', '2',
                      '--trials', '3']) == 0
    tuned = next(tmp_path.glob('*/tuned.yaml'))
    assert load_scenario(str(written[1]), str(tuned)).config.model.n == 5


@pytest.mark.dds
def test_the_demo_settles_it_over_dds(written, ros_env, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    assert demo.main(['--config', str(written[1]), '--duration', '4',
                      '--domain-id', os.environ['ROS_DOMAIN_ID']]) == 0
    summary = json.loads(next(tmp_path.glob('*/summary.json')).read_text())
    assert summary['final_error_norm'] < 1e-3
    # The plant's counts, as its last /diagnostics report gave them.
    diag = summary['plant_diagnostics']
    assert f"plant at its last report (step {diag['step']:.0f}): " \
        f"{diag['lockstep_timeouts']:.0f} lockstep timeouts" in capsys.readouterr().out


REFUSED = {
    'a prismatic joint': ({'kinds': ('revolute', 'revolute', 'prismatic', 'revolute',
                                     'revolute')},
                          "urdf_path: joint 'j3' is prismatic"),
    'a movable side branch': ({'branch': 'revolute'}, "--tip: link 'l2' between the base "
                              "and the tip carries a branch ('camera': 0.3 kg, movable "
                              'joints camera_mount)'),
    'no effort limit': ({'effort': False}, "urdf: joint 'j3' has no <limit effort>"),
}


def errors(capsys):
    """Return the lines on stderr but PyBullet's notes, said once per process (not a fault)."""
    return [line for line in capsys.readouterr().err.strip().splitlines()
            if not line.startswith('note: ')]


@pytest.mark.parametrize('case', REFUSED)
def test_a_urdf_the_model_cannot_hold_is_one_line_and_no_file(case, tmp_path, capsys):
    kwargs, message = REFUSED[case]
    urdf = tmp_path / 'arm.urdf'
    urdf.write_text(five_joint_urdf(**kwargs))
    assert new_config.main([str(urdf), '--tip', 'flange', '--output',
                            str(tmp_path / 'arm.yaml')]) == 2
    err = errors(capsys)
    assert err == [err[0]] and err[0].startswith(f'error: {message}'), err
    assert not (tmp_path / 'arm.yaml').exists()


def weak_urdf(j2_effort):
    """Return the five-joint arm with joint j2's effort limit set to ``j2_effort`` N m."""
    head, j2 = five_joint_urdf().split('<joint name="j2"')
    return f'{head}<joint name="j2"' + j2.replace('effort="120"', f'effort="{j2_effort}"', 1)


def test_limits_the_mass_box_rule_cannot_meet_are_refused_unless_forced(tmp_path, capsys):
    """At 40 N m gravity takes 87 % of j2's limit even at the 1 +- 0.05 box (70 % allowed)."""
    urdf, output = tmp_path / 'weak.urdf', tmp_path / 'weak.yaml'
    urdf.write_text(weak_urdf(40))
    argv = [str(urdf), '--tip', 'flange', '--output', str(output)]
    assert new_config.main(argv) == 2
    err = errors(capsys)
    message = ('at the narrowest link-mass box, 1 +- 0.05, gravity and friction take 87 % of '
               "the effort limit of joint 'j2' (40 N m), more than the 70 %")
    assert len(err) == 1 and err[0].startswith(f'error: effort_limits: {message}'), err
    assert 'raise that joint' in err[0] and err[0].endswith('--force writes the file anyway')
    assert not output.exists()
    assert new_config.main([*argv, '--force']) == 0
    assert f'warning: {message}' in capsys.readouterr().err
    values = yaml.safe_load(output.read_text())['regulator']['ros__parameters']
    assert (values['mass_scale_lower'], values['mass_scale_upper']) == (0.95, 1.05)
    config = load_scenario(str(output)).config
    assert np.all(torque_bound_per_joint(config) <= config.effort_limits)


@pytest.mark.parametrize('text, tip, message', [
    (five_joint_urdf()[:700], 'flange', "urdf: '{urdf}' is not well-formed XML: "),
    (five_joint_urdf(), 'l2', "--tip: 2 movable joint(s) (j1, j2) from 'base' to 'l2', "
     'fewer than the 3 axes of the task space'),
    (weak_urdf(25), 'flange', 'effort_limits: at the narrowest link-mass box, 1 +- 0.05, '
     'gravity and friction take 139 %'),
])
def test_a_urdf_the_task_cannot_use_is_one_line_and_no_file(text, tip, message, tmp_path,
                                                            capsys):
    urdf, output = tmp_path / 'arm.urdf', tmp_path / 'arm.yaml'
    urdf.write_text(text)
    assert new_config.main([str(urdf), '--tip', tip, '--output', str(output)]) == 2
    err = errors(capsys)
    assert len(err) == 1 and err[0].startswith('error: ' + message.format(urdf=urdf)), err
    assert '--force' not in err[0]      # none of these would be written with it
    assert not output.exists()


def test_an_existing_file_is_kept_without_force(written, capsys):
    before = written[1].read_text()
    assert new_config.main([str(written[0]), '--tip', 'flange', '--output',
                            str(written[1])]) == 2
    assert errors(capsys)[0].startswith(f"error: --output: '{written[1]}' exists")
    assert written[1].read_text() == before


def test_an_arm_pybullet_cannot_integrate_is_warned_about(tmp_path, capsys):
    output = tmp_path / 'xarm.yaml'
    assert new_config.main(['pybullet_data/xarm/xarm6_robot.urdf', '--tip', 'link6',
                            '--output', str(output)]) == 0
    err = capsys.readouterr().err
    assert 'warning: PyBullet cannot simulate this arm at time_step 0.001 s' in err
    assert "joint 'joint6' moves at" in err and output.exists()
