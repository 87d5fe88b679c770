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

"""The batched Monte-Carlo loop against the scalar core, and its torque-bound check."""

import json

from adaptive_regulator.core.bounds import torque_bound_per_joint
from adaptive_regulator.core.plant import PlanarPlant
from adaptive_regulator.core.regulator import DixonRegulator, Estimates
from adaptive_regulator.tools import montecarlo
from adaptive_regulator.tools.scenario import load_scenario
import numpy as np
import pytest

BASE = 'config/paper_two_link.yaml'


@pytest.fixture(scope='module')
def setup():
    config, _, plant, _, _, dt, *_ = load_scenario(BASE)
    config = config.with_setpoint(montecarlo.SETPOINT)
    plants, est, q0, _ = montecarlo.draw(config, plant.link_masses, 6,
                                         np.random.default_rng(21))
    return config, plants, est, q0, dt


def test_draws_lie_in_the_boxes_and_reach_the_setpoint(setup):
    config, plants, est, q0, _ = setup
    reach = np.linalg.norm(config.setpoint)
    for i in range(len(q0)):
        assert config.phi_j_box.contains(plants.lengths[i])
        assert config.phi_box.contains(plants.coulomb_friction[i])
        assert config.phi_j_box.contains(est.phi_j_hat[i])
        assert config.phi_box.contains(est.phi_hat[i])
        lengths = plants.lengths[i]
        assert abs(lengths[0] - lengths[1]) < reach < lengths.sum()
    assert np.all(plants.coulomb_friction > 0)


def test_batched_loop_matches_the_scalar_core(setup):
    """The scalar core (DixonRegulator, PlanarPlant.step) per plant against one batched loop."""
    config, plants, est, q0, dt = setup
    batch = DixonRegulator(config, est)
    q, qdot, taus = q0.copy(), np.zeros_like(q0), []
    for k in range(400):
        q, qdot, tau, _ = montecarlo.advance(batch, plants, q, qdot, dt, first=k == 0)
        taus.append(tau)
    for i in range(len(q0)):
        plant = PlanarPlant(plants.lengths[i], plants.masses[i], plants.coulomb_friction[i],
                            np.zeros(2))
        reg = DixonRegulator(config, Estimates(est.phi_hat[i], est.phi_j_hat[i]))
        qi, qdoti = q0[i].copy(), np.zeros(2)
        for k in range(400):
            x = config.model.forward_kinematics(qi, plant.link_lengths)
            tau, _ = reg.step(qi, qdoti, x, dt if k else 0.0)
            np.testing.assert_allclose(tau, taus[k][i], rtol=1e-9, atol=1e-9)
            qi, qdoti = plant.step(qi, qdoti, tau, dt)
        np.testing.assert_allclose(qi, q[i], rtol=0, atol=1e-11)
        np.testing.assert_allclose(qdoti, qdot[i], rtol=0, atol=1e-9)
        np.testing.assert_allclose(reg.estimates.phi_j_hat, batch.estimates.phi_j_hat[i],
                                   rtol=0, atol=1e-12)


class Understated(DixonRegulator):
    """The regulator claiming a fifth of its true a-priori bound."""

    def torque_bound(self):
        return 0.2 * super().torque_bound()


def test_understated_bound_fails_the_check(setup):
    config, plants, est, q0, dt = setup
    out = montecarlo.run(config, plants, est, q0, dt, 0.3, 4)
    assert np.all(out.worst <= 1.0) and np.all(out.peak > 0) and out.finite.all()
    with pytest.raises(montecarlo.BoundExceeded, match='exceeds the a-priori bound'):
        montecarlo.run(config, plants, est, q0, dt, 0.3, 4, controller_class=Understated)


@pytest.mark.parametrize('engine', ['numpy', 'compiled'])
def test_command_fails_loudly_on_a_violated_bound(tmp_path, monkeypatch, capsys, engine):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    monkeypatch.setattr(DixonRegulator, 'torque_bound',
                        lambda self: 0.2 * torque_bound_per_joint(self.config))
    monkeypatch.setattr(montecarlo, 'torque_bound_per_joint',
                        lambda config: 0.2 * torque_bound_per_joint(config))
    rc = montecarlo.main(['--plants', '8', '--duration', '0.2', '--engine', engine])
    assert rc == 1
    assert 'torque bound violated' in capsys.readouterr().err


def test_command_reports_figures(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    assert montecarlo.main(['--plants', '30', '--duration', '1.0', '--chunk', '16']) == 0
    folder = next(tmp_path.iterdir())
    summary = json.loads((folder / 'summary.json').read_text())
    rows = np.genfromtxt(folder / 'plants.csv', delimiter=',', names=True)
    assert summary['plants'] == len(rows) == 30
    # The summary is what the per-plant table says, plant by plant.
    settled = rows['settle_time_s'] <= 1.0 - montecarlo.HOLD       # nan: never settled
    assert summary['converged_fraction'] == pytest.approx(settled.mean())
    assert summary['final_error_percentiles_mm']['50'] == pytest.approx(
        1000 * np.median(rows['final_error_m']))
    config = load_scenario(BASE)[0]
    peaks = np.column_stack([rows['peak_tau1'], rows['peak_tau2']])
    np.testing.assert_allclose(summary['worst_peak_over_bound'],
                               (peaks / torque_bound_per_joint(config)).max(axis=0))
    steps = round(1.0 / summary['dt_s']) + 1
    assert summary['plant_steps_per_s'] == pytest.approx(30 * steps / summary['wall_time_s'])
    run_line, printed = capsys.readouterr().out.split('\n', 1)
    assert run_line.startswith('run folder: ') and json.loads(printed) == summary


@pytest.mark.parametrize('engine', ['compiled', 'numpy'])
def test_command_runs_a_family(tmp_path, monkeypatch, engine):
    """--family camera60: the true [a, b] and the check against the rotated box's bound."""
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    assert montecarlo.main(['--plants', '12', '--duration', '0.5', '--family', 'camera60',
                            '--engine', engine, '--workers', '1']) == 0
    folder = next(tmp_path.iterdir())
    assert json.loads((folder / 'summary.json').read_text())['family'] == 'camera60'
    rows = np.genfromtxt(folder / 'plants.csv', delimiter=',', names=True)
    angle = np.arctan2(rows['true_b1'], rows['true_a1'])
    np.testing.assert_allclose(np.arctan2(rows['true_b2'], rows['true_a2']), angle)
    assert np.all(np.abs(angle) <= np.radians(60.0)) and np.ptp(angle) > 0.5


def test_convergence_needs_the_error_to_stay_below_1mm_for_the_hold_time():
    final = np.array([1e-4, 1e-4, 1e-4, 5e-3])
    settle = np.array([2.0, 19.5, np.nan, np.nan])
    summary = montecarlo.report(final, settle, np.ones(2), 20.0)
    assert summary['converged_fraction'] == 0.25
    assert summary['settle_time_percentiles_s']['50'] == 2.0


def diverging(plants, rows):
    """Return ``plants`` with the masses of ``rows`` at 1e-200 kg: det M underflows to 0."""
    masses = plants.masses.copy()
    masses[rows] = 1e-200
    return montecarlo.TwoLinkBatch(plants.lengths, masses, plants.coulomb_friction)


def test_a_diverging_plant_is_a_counted_failure_not_a_settled_one(setup):
    config, plants, est, q0, dt = setup
    rows = [1, 4]
    bad = diverging(plants, rows)
    # The construction does diverge: the first plant step already leaves the reals.
    q, qdot = bad.step(q0, np.zeros_like(q0), np.ones_like(q0), dt)
    assert not np.isfinite(qdot[rows]).all() and np.isfinite(qdot[[0, 2, 3, 5]]).all()
    out = montecarlo.run(config, bad, est, q0, dt, 1.5, 4)
    np.testing.assert_array_equal(np.flatnonzero(~out.finite), rows)
    assert np.isnan(out.settle[rows]).all() and np.isinf(out.final[rows]).all()
    # The healthy plants are what they are without the diverging ones.
    good = [0, 2, 3, 5]
    ref = montecarlo.run(config, plants[good], Estimates(est.phi_hat[good], est.phi_j_hat[good]),
                         q0[good], dt, 1.5, 4)
    np.testing.assert_array_equal(out.final[good], ref.final)
    np.testing.assert_array_equal(out.worst, ref.worst)
    # A settle time of 0.2 s counts, with HOLD = 1 s of a 1.5 s run; the NaN plants never do.
    settle = out.settle.copy()
    settle[good] = 0.2
    summary = montecarlo.report(out.final, settle, out.worst, 1.5, out.finite)
    assert summary['converged_fraction'] == pytest.approx(4 / 6)
    assert summary['nonfinite_plants'] == 2 and summary['nonfinite_first'] == rows


def test_command_exits_1_and_names_the_nonfinite_plants(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    draw = montecarlo.draw

    def bad_draw(*args, **kwargs):
        plants, *rest = draw(*args, **kwargs)
        return (diverging(plants, [3]), *rest)

    monkeypatch.setattr(montecarlo, 'draw', bad_draw)
    assert montecarlo.main(['--plants', '5', '--duration', '0.1']) == 1
    err = capsys.readouterr().err
    assert '1 plants had a NaN or Inf' in err and '[3]' in err
    summary = json.loads(next(tmp_path.iterdir()).joinpath('summary.json').read_text())
    assert summary['nonfinite_plants'] == 1
