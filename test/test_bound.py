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

"""The bound's breakdown (core/bounds.py), the `bound` command and the start-up refusal."""

from dataclasses import replace

from adaptive_regulator.core.bounds import (bound_breakdown, check_effort_limits,
                                            torque_bound_per_joint)
from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.core.models import PlanarArm, TwoLinkArm
from adaptive_regulator.core.regulator import RegulatorConfig
from adaptive_regulator.tools.commands import bound
from adaptive_regulator.tools.lib.scenario import load_regulator, load_sections
import numpy as np
import pytest
import yaml

PAPER = 'config/paper_two_link.yaml'
IIWA = 'config/kuka_iiwa.yaml'


def paper(limits=(150.0, 50.0), kp=(120.0, 80.0), kv=(1.0, 1.0)):
    config, _ = RegulatorConfig.create(
        TwoLinkArm(), setpoint=[2.6, -0.08], kp=kp, kv=kv, epsilon=0.005,
        gamma_dynamic=[0.35, 0.025], gamma_kinematic=[0.015, 0.0015], phi_initial=[0, 0],
        phi_lower=[0, 0], phi_upper=[1, 1], phi_j_initial=[0.36, 0.162],
        phi_j_lower=[0.1, 0.05], phi_j_upper=[2.0, 1.0], effort_limits=limits)
    return config


def test_parts_of_the_paper_bound_by_hand():
    b = bound_breakdown(paper())
    # Friction box [0, 1] per joint; lengths up to 2 and 1: joint 1 sees L1 + L2, joint 2 L2.
    np.testing.assert_allclose(b.friction, [1.0, 1.0])
    np.testing.assert_allclose(b.gravity, [0.0, 0.0])
    np.testing.assert_allclose(b.kinematic_per_kp, [3.0, 1.0])
    norm = np.hypot(120.0, 80.0)
    np.testing.assert_allclose(b.total, [1 + 3 * norm + 1, 1 + norm + 1])
    np.testing.assert_allclose(b.total, [434.67, 146.22], atol=0.005)   # config comment
    np.testing.assert_allclose(b.total, torque_bound_per_joint(paper()))


def test_largest_kp_scale_is_the_edge_of_the_limits():
    config = paper()
    scale = bound_breakdown(config).kp_scale_max()
    fits = paper(kp=scale * config.kp)
    assert np.all(torque_bound_per_joint(fits) <= config.effort_limits * (1 + 1e-12))
    above = torque_bound_per_joint(paper(kp=scale * (1 + 1e-6) * config.kp))
    assert np.any(above > config.effort_limits)
    assert bound_breakdown(config).limiting_joint() == 1       # 48 / 144.2 < 148 / 432.7


def test_refusal_gives_the_breakdown_and_the_fix_in_numbers():
    config = paper()
    with pytest.raises(ConfigError) as err:
        check_effort_limits(config)
    assert err.value.parameter == 'effort_limits'
    text = str(err.value)
    assert '\n' not in text
    for line in bound_breakdown(config).fixes():
        assert line in text
    # Joint 2 (limit 50): room 50 - 1 - 1 = 48 N m for the kinematic part 144.2 N m.
    assert 'scale kp by <= {:.4f}'.format(48 / np.hypot(120, 80)) in text
    assert 'joint 1: bound 434.7 N m > limit 150.0 N m' in text


def test_gravity_alone_over_the_limit_says_no_kp_fits():
    model = PlanarArm(2, gravity=9.81)
    config, _ = RegulatorConfig.create(
        model, setpoint=[1.0, 0.5], kp=[10.0, 10.0], kv=[1.0, 1.0], epsilon=0.01,
        gamma_dynamic=[1.0] * 4, gamma_kinematic=[1.0] * 2,
        phi_initial=[2.0, 1.0, 0.0, 0.0], phi_lower=[0.0, 0.0, 0.0, 0.0],
        phi_upper=[4.0, 2.0, 0.5, 0.5], phi_j_initial=[1.0, 1.0], phi_j_lower=[0.5, 0.5],
        phi_j_upper=[1.5, 1.5], effort_limits=[50.0, 50.0])
    b = bound_breakdown(config)
    # Joint 1: g (theta1 + theta2) + Fs1 = 9.81 * 6 + 0.5.
    np.testing.assert_allclose(b.gravity, [9.81 * 6, 9.81 * 2])
    assert b.kp_scale_max() == 0.0
    (line,) = b.fixes()
    assert line.startswith('joint 1:') and 'no Kp fits' in line
    assert f'{(50 - 1) / (9.81 * 6 + 0.5):.3f} x its size' in line
    with pytest.raises(ConfigError, match='no Kp fits'):
        check_effort_limits(config)
    # No limits: nothing to refuse, and the bound by hand, joint 1 seeing both links:
    # g (4 + 2) + 0.5 + ||Kp|| (1.5 + 1.5) + kv_1 and g 2 + 0.5 + ||Kp|| 1.5 + kv_2.
    norm = np.hypot(10.0, 10.0)
    np.testing.assert_allclose(check_effort_limits(replace(config, effort_limits=None)),
                               [9.81 * 6 + 0.5 + 3 * norm + 1, 9.81 * 2 + 0.5 + 1.5 * norm + 1],
                               rtol=1e-12)


def table_rows(out, width=9):
    """
    Return {joint: the numbers of its row} of the table with ``width`` columns.

    The bound's (9): gravity, friction, per unit, kinematic, kv, bound, limit, margin;
    the damping rule's (4): M_ii, kv, kv dt / M_ii.
    """
    rows = [line.strip('|').split('|') for line in out.splitlines()
            if line.startswith('| ') and not line.startswith('| joint |')]
    return {cells[0].strip(): [float(c) for c in cells[1:]] for cells in rows
            if len(cells) == width}


def test_command_on_the_paper_file_gives_the_bound_by_hand(tmp_path, capsys):
    assert bound.main([PAPER]) == 0
    out = capsys.readouterr().out
    # Friction box [0, 1], lengths up to [2, 1] m, limits [500, 200] N m: joint 1 sees
    # L1 + L2 = 3 m, joint 2 L2 = 1 m (the table rounds to 2 decimals, the margin to 1).
    norm = np.hypot(120.0, 80.0)
    expected = {'joint1': [0.0, 1.0, 3.0, 3 * norm, 1.0, 2 + 3 * norm, 500.0, 498 - 3 * norm],
                'joint2': [0.0, 1.0, 1.0, norm, 1.0, 2 + norm, 200.0, 198 - norm]}
    rows = table_rows(out)
    assert rows.keys() == expected.keys()
    for joint, values in expected.items():
        np.testing.assert_allclose(rows[joint], values, atol=0.051, err_msg=joint)
    assert f'largest Kp that fits with this kv: {498 / (3 * norm):.4f} x kp' in out
    assert 'limited by joint 1' in out and 'the bound fits every effort limit' in out
    override = tmp_path / 'limits.yaml'
    override.write_text(yaml.safe_dump(
        {'regulator': {'ros__parameters': {'effort_limits': [150.0, 50.0]}}}))
    assert bound.main([PAPER, str(override)]) == 1
    out = capsys.readouterr().out
    assert f'largest Kp that fits with this kv: {48 / np.hypot(120, 80):.4f} x kp' in out
    assert '2 joints over their limit' in out


def test_command_on_a_urdf_arm_offline(capsys):
    assert bound.main([IIWA]) == 0
    rows = table_rows(capsys.readouterr().out)
    section = load_sections(IIWA)['regulator']
    assert list(rows) == section['joints']
    norm = np.linalg.norm(section['kp'])
    for joint, kv in zip(section['joints'], section['kv']):
        gravity, friction, per_unit, kinematic, damping, total, limit, _ = rows[joint]
        assert friction == 0.0 and damping == kv and limit == 300.0
        assert kinematic == pytest.approx(norm * per_unit, abs=0.01 * norm)
        assert total == pytest.approx(gravity + friction + kinematic + damping, abs=0.02)
    # Joint 1 moves every component of phi_J, with unit regressor bounds: its part per
    # unit of ||Kp|| is the sum of phi_j_upper.  Its axis is vertical: no gravity torque.
    # The tool offset lies on joint 7's axis: no kinematic part there.
    assert rows['lbr_iiwa_joint_1'][2] == pytest.approx(sum(section['phi_j_upper']))
    assert rows['lbr_iiwa_joint_1'][0] == 0.0 and rows['lbr_iiwa_joint_7'][3] == 0.0
    config = load_regulator(IIWA)[0]
    np.testing.assert_allclose([rows[j][5] for j in section['joints']],
                               torque_bound_per_joint(config), atol=0.005)


def test_a_urdf_arm_gets_the_damping_rule_with_pybullets_inertias(tmp_path, capsys):
    """kv_i dt / M_ii per joint, M_ii PyBullet's smallest over seeded poses; 0.4 at most."""
    assert bound.main([IIWA]) == 0
    rows = table_rows(capsys.readouterr().out, width=4)
    section = load_sections(IIWA)['regulator']
    assert list(rows) == section['joints']
    for joint, kv in zip(section['joints'], section['kv']):
        inertia, shown_kv, ratio = rows[joint]
        assert shown_kv == kv and ratio == pytest.approx(kv * 0.001 / inertia, rel=2e-3)
    # Joint 7 turns link 7 alone, its centre of mass on the axis: M_77 is its izz.
    assert rows['lbr_iiwa_joint_7'][0] == pytest.approx(0.001, rel=1e-3)
    heavy = tmp_path / 'heavy.yaml'
    heavy.write_text('regulator:\n  ros__parameters:\n    kv: [10.0, 10.0, 5.0, 5.0, 2.0, '
                     '2.0, 1.5]\n')
    assert bound.main([IIWA, str(heavy)]) == 0
    assert 'lbr_iiwa_joint_7: kv dt / M_ii above 0.4; keep kv <= 0.4' in capsys.readouterr().out


def test_command_names_a_bad_file(capsys):
    assert bound.main(['no_such_file.yaml']) == 2
    assert capsys.readouterr().err.startswith('error: params_file: ')
