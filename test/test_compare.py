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

"""The baselines, the rotated-camera model and the comparison's pinned figures."""

import json

from adaptive_regulator.core.models import PlanarArm, RotatedPlanarArm
from adaptive_regulator.core.regulator import DixonRegulator
from adaptive_regulator.tools.commands import compare
from adaptive_regulator.tools.lib.baselines import DataSheetPD, KnownModel, StaticJacobian
from adaptive_regulator.tools.lib.scenario import load_scenario
import numpy as np
import pytest

BASE = 'config/paper_two_link.yaml'


def rotation(theta):
    return np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])


@pytest.mark.parametrize('n', [2, 3])
def test_rotated_arm_regressor_matches_finite_differences(n):
    """Y_J phi_J == J^T xi with J from central differences of h (Property 6)."""
    model, rng, h = RotatedPlanarArm(n), np.random.default_rng(11), 1e-6
    assert model.p2 == 2 * n
    for _ in range(50):
        q, xi = rng.uniform(-np.pi, np.pi, n), rng.normal(size=2)
        phi_j = model.rotated(rng.uniform(0.1, 2.0, n), rng.uniform(-np.pi, np.pi))
        jac = np.stack([(model.forward_kinematics(q + h * d, phi_j)
                         - model.forward_kinematics(q - h * d, phi_j)) / (2 * h)
                        for d in np.eye(n)], axis=-1)
        np.testing.assert_allclose(model.Y_J(q, xi) @ phi_j, jac.T @ xi, atol=1e-8)
        assert np.all(np.abs(model.Y_J(q, xi)) <= np.linalg.norm(xi) * model.Y_J_bound()
                      + 1e-12)


def test_rotated_arm_is_the_planar_arm_seen_through_a_turned_camera():
    model, arm, rng = RotatedPlanarArm(3), PlanarArm(3), np.random.default_rng(12)
    q, lengths, theta = rng.uniform(-np.pi, np.pi, (20, 3)), np.array([1.0, 0.7, 0.4]), 0.35
    x = model.forward_kinematics(q, model.rotated(lengths, theta))
    np.testing.assert_allclose(x, arm.forward_kinematics(q, lengths) @ rotation(theta).T,
                               atol=1e-12)
    assert np.all(np.linalg.norm(x, axis=1) <= model.max_reach(model.rotated(lengths, 0.5)))


def test_static_jacobian_is_the_law_with_adaptation_off():
    setup = load_scenario(BASE)
    config, est = setup.config, setup.estimates
    static, rng = StaticJacobian(config, est), np.random.default_rng(13)
    for _ in range(20):
        q, qdot, x = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        np.testing.assert_array_equal(static.step(q, qdot, x, 0.1)[0],
                                      DixonRegulator(config, est).step(q, qdot, x, 0.0)[0])
    np.testing.assert_array_equal(static.estimates.phi_j_hat, est.phi_j_hat)


def test_known_model_is_transpose_jacobian_pd_with_exact_compensation():
    config, est, plant = load_scenario(BASE, 'config/paper_two_link_friction.yaml',
                                       'config/unknown_tool_length.yaml')[:3]
    assert np.all(plant.coulomb_friction > 0) and plant.link_lengths[1] == 0.972
    ideal, rng = KnownModel(config, plant), np.random.default_rng(14)
    lengths = plant.link_lengths
    for _ in range(20):
        q, qdot, x = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        jac = PlanarArm(2).jacobian(q, lengths)
        expected = (plant.coulomb_friction * np.sign(qdot)
                    - jac.T @ (config.kp * np.tanh(x - config.setpoint))
                    - config.kv * np.tanh(qdot))
        np.testing.assert_allclose(ideal.step(q, qdot, x, 1e-3)[0], expected, atol=1e-12)


@pytest.mark.parametrize('q0, elbow', [([0.5, -0.5], -1), ([0.5, 0.5], 1)])
def test_data_sheet_goal_is_the_ik_branch_nearest_q0(q0, elbow):
    config = load_scenario(BASE).config
    user = DataSheetPD(config, compare.DATASHEET_LENGTHS, q0)
    np.testing.assert_allclose(PlanarArm(2).forward_kinematics(user.q_d,
                                                               compare.DATASHEET_LENGTHS),
                               config.setpoint, atol=1e-9)
    assert np.sign(user.q_d[1]) == elbow
    if elbow < 0:   # the paper's q_d = [0, -5.7 deg]
        np.testing.assert_allclose(np.degrees(user.q_d), [0.0, -5.7], atol=0.05)
    np.testing.assert_allclose(user.torque_bound(), user.kq + config.kv)


# REGRESSION PINS, not derived figures: what the paper scenario gave over 20 s when they were
# last checked by hand (2026-12-15): (final |e| [m], settle time 1 mm [s] or None, peak
# |tau| [N m]).  They catch any change of the simulated numbers; after an intended change,
# regenerate them with `compare --duration 20 --scenarios paper` (compare.json) and say why
# in CHANGELOG.md.
PINNED = {
    'adaptive (Dixon)': (5.0587e-4, 15.923, [32.4565, 9.5461]),
    'static Jacobian': (6.3001e-5, 8.913, [32.4566, 9.5461]),
    'known model': (7.8692e-5, 17.859, [162.281, 47.7305]),
    'data-sheet PD': (0.362453, None, [250.232, 47.4119]),
}


def test_paper_comparison_matches_the_regression_pins():
    _, rows = compare.run_scenario(compare.SCENARIOS[0], 20.0)
    assert list(rows) == list(PINNED)
    for name, (final, settle, peak) in PINNED.items():
        row = rows[name]
        assert row['final_error_m'] == pytest.approx(final, rel=1e-3), name
        if settle is None:
            assert row['settle_time_1mm_s'] is None, name
        else:
            assert row['settle_time_1mm_s'] == pytest.approx(settle, abs=2e-3), name
        np.testing.assert_allclose(row['peak_tau'], peak, rtol=1e-4, err_msg=name)
        assert row['within_bound'], name


def test_command_writes_table_plots_and_json(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    assert compare.main(['--duration', '0.2', '--scenarios', 'tool', 'camera20']) == 0
    folder = next(tmp_path.iterdir())
    table = (folder / 'compare.md').read_text()
    assert table in capsys.readouterr().out
    assert table.count('| data-sheet PD |') == 2
    assert (folder / 'camera20.png').read_bytes()[:4] == b'\x89PNG'
    results = json.loads((folder / 'compare.json').read_text())
    assert set(results) == {'tool', 'camera20'}
    assert all(row['within_bound'] for rows in results.values() for row in rows.values())
