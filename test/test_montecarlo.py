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

from adaptive_regulator.batch import two_link, urdf_plants
from adaptive_regulator.batch.convergence import HOLD, settle_times
from adaptive_regulator.batch.draws import BatchResult, Draw
from adaptive_regulator.batch.figures import BoundExceeded, check_bound, report
from adaptive_regulator.batch.loop import closed_loop
from adaptive_regulator.batch.simulate import simulate
from adaptive_regulator.core.bounds import torque_bound_per_joint
from adaptive_regulator.core.plant import PlanarPlant
from adaptive_regulator.core.regulator import DixonRegulator, Estimates
from adaptive_regulator.tools.commands import montecarlo
from adaptive_regulator.tools.lib.scenario import load_scenario
import numpy as np
import pytest

BASE = 'config/paper_two_link.yaml'


@pytest.fixture(scope='module')
def setup():
    scenario = load_scenario(BASE)
    config = scenario.config.with_setpoint(two_link.SETPOINT)
    draw, _ = two_link.draw(config, scenario.plant.link_masses, 6, np.random.default_rng(21))
    return config, draw.plants, draw.estimates, draw.q0, scenario.dt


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
    stepper, taus = plants.start(config.model, q0, dt), []
    closed_loop(batch, stepper, dt, 400, lambda k, q, qdot, x, tau, e: taus.append(tau))
    q, qdot = stepper.q, stepper.qdot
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


def test_understated_bound_fails_the_check(setup):
    config, plants, est, q0, dt = setup
    out = simulate(config, Draw(plants, est, q0), dt, 301, 'numpy')
    bound = torque_bound_per_joint(config)
    worst = check_bound(out.peak, bound, out.finite)
    assert np.all(worst <= 1.0) and np.all(out.peak > 0) and out.finite.all()
    np.testing.assert_allclose(worst, (out.peak / bound).max(axis=0))
    with pytest.raises(BoundExceeded, match='exceeds the a-priori bound'):
        check_bound(out.peak, 0.2 * bound, out.finite)


@pytest.mark.parametrize('engine', ['numpy', 'compiled'])
def test_command_fails_loudly_on_a_violated_bound(tmp_path, monkeypatch, capsys, engine):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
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
    settled = rows['settle_time_s'] <= 1.0 - HOLD       # nan: never settled
    assert summary['converged_fraction'] == pytest.approx(settled.mean())
    assert summary['final_error_percentiles_mm']['50'] == pytest.approx(
        1000 * np.median(rows['final_error_m']))
    config = load_scenario(BASE).config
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
    result = BatchResult(final, np.zeros(4), np.zeros((4, 2)), np.ones(4, dtype=bool), None)
    summary = report(result, settle, np.ones(2), 20.0)
    assert summary['converged_fraction'] == 0.25
    assert summary['settle_time_percentiles_s']['50'] == 2.0


def diverging(plants, rows):
    """Return ``plants`` with the masses of ``rows`` at 1e-200 kg: det M underflows to 0."""
    masses = plants.masses.copy()
    masses[rows] = 1e-200
    return two_link.TwoLinkBatch(plants.lengths, masses, plants.coulomb_friction)


def test_a_diverging_plant_is_a_counted_failure_not_a_settled_one(setup):
    config, plants, est, q0, dt = setup
    rows = [1, 4]
    bad = diverging(plants, rows)
    # The construction does diverge: the first plant step already leaves the reals.
    q, qdot = bad.step(q0, np.zeros_like(q0), np.ones_like(q0), dt)
    assert not np.isfinite(qdot[rows]).all() and np.isfinite(qdot[[0, 2, 3, 5]]).all()
    bound = torque_bound_per_joint(config)
    out = simulate(config, Draw(bad, est, q0), dt, 1501, 'numpy')
    np.testing.assert_array_equal(np.flatnonzero(~out.finite), rows)
    assert np.isnan(settle_times(out, dt, 1501)[rows]).all()
    # The healthy plants are what they are without the diverging ones.
    good = [0, 2, 3, 5]
    ref = simulate(config, Draw(plants[good], Estimates(est.phi_hat[good], est.phi_j_hat[good]),
                                q0[good]), dt, 1501, 'numpy')
    np.testing.assert_array_equal(out.final[good], ref.final)
    worst = check_bound(out.peak, bound, out.finite)
    np.testing.assert_array_equal(worst, check_bound(ref.peak, bound, ref.finite))
    # A settle time of 0.2 s counts, with HOLD = 1 s of a 1.5 s run; the NaN plants never do.
    settle = settle_times(out, dt, 1501)
    settle[good] = 0.2
    summary = report(out, settle, worst, 1.5)
    assert summary['converged_fraction'] == pytest.approx(4 / 6)
    assert summary['nonfinite_plants'] == 2 and summary['nonfinite_first'] == rows


def test_command_exits_1_and_names_the_nonfinite_plants(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    draw = two_link.draw

    def bad_draw(*args, **kwargs):
        good, acceptance = draw(*args, **kwargs)
        return Draw(diverging(good.plants, [3]), good.estimates, good.q0), acceptance

    monkeypatch.setattr(two_link, 'draw', bad_draw)
    assert montecarlo.main(['--plants', '5', '--duration', '0.1']) == 1
    err = capsys.readouterr().err
    assert '1 plants had a NaN or Inf' in err and '[3]' in err
    summary = json.loads(next(tmp_path.iterdir()).joinpath('summary.json').read_text())
    assert summary['nonfinite_plants'] == 1


IIWA = 'config/kuka_iiwa.yaml'


def test_a_urdf_arm_runs_in_the_serial_engine_and_reports_each_plants_truth(
        tmp_path, monkeypatch):
    """On the iiwa: urdf_plants' draw of the seed, simulated as simulate does, plant by plant."""
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    assert montecarlo.main([IIWA, '--plants', '5', '--duration', '0.3', '--seed', '4',
                            '--chunk', '3', '--workers', '1']) == 0
    folder = next(tmp_path.iterdir())
    summary = json.loads((folder / 'summary.json').read_text())
    rows = np.genfromtxt(folder / 'plants.csv', delimiter=',', names=True)
    setup = load_scenario(IIWA)
    assert summary['engine'] == 'serial' and summary['setpoint'] == setup.config.setpoint.tolist()
    draw = urdf_plants.draw(setup.config, setup, 5, np.random.default_rng(4))
    result = simulate(setup.config, draw, setup.dt, round(0.3 / setup.dt) + 1, 'serial')
    np.testing.assert_array_equal(rows['final_error_m'], result.final)
    header = (folder / 'plants.csv').read_text().split('\n', 1)[0].split(',')
    names = [f'true_{name}' for name in draw.plants.phi_j_names]
    assert header[7:7 + draw.plants.phi_j.shape[1]] == names
    truth = np.genfromtxt(folder / 'plants.csv', delimiter=',', skip_header=1)
    np.testing.assert_array_equal(truth[:, :7], draw.plants.mass_scale)
    np.testing.assert_array_equal(truth[:, 7:7 + draw.plants.phi_j.shape[1]], draw.plants.phi_j)
    peaks = np.column_stack([rows[f'peak_tau{i}'] for i in range(1, 8)])
    np.testing.assert_array_equal(peaks, result.peak)


def test_stiction_plants_run_and_are_reported_in_the_engine_that_has_it(tmp_path, monkeypatch):
    """kuka_iiwa_friction.yaml's sim uses 'stiction', which only the pybullet engine models."""
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    assert montecarlo.main([IIWA, 'config/kuka_iiwa_friction.yaml', '--plants', '2',
                            '--duration', '0.05', '--workers', '1']) == 0
    folder = next(tmp_path.iterdir())
    assert json.loads((folder / 'summary.json').read_text())['engine'] == 'pybullet'


@pytest.mark.parametrize('flag', [['--setpoint', '0.5', '0.2'], ['--family', 'camera60']])
def test_a_two_link_option_on_a_urdf_arm_is_a_bad_input(tmp_path, monkeypatch, capsys, flag):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    assert montecarlo.main([IIWA, '--plants', '2', *flag]) == 2
    assert f'error: {flag[0]}: applies to the two-link arm only' in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
