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

"""URDF plants for `tune`: the draw, the PyBullet loop against the node's law, executors."""

from concurrent.futures import ProcessPoolExecutor

from adaptive_regulator.batch import urdf_plants, workers
from adaptive_regulator.batch.draws import Draw
from adaptive_regulator.batch.simulate import Piece, run_piece, simulate
from adaptive_regulator.core.bounds import torque_bound_per_joint
from adaptive_regulator.core.regulator import DixonRegulator, Estimates
from adaptive_regulator.tools.commands import tune
from adaptive_regulator.tools.lib.gain_search import evaluate
from adaptive_regulator.tools.lib.scenario import load_scenario
from conftest import pybullet_loop, scenario_arm
import numpy as np
import pybullet
import pytest

IIWA = 'config/kuka_iiwa.yaml'


@pytest.fixture(scope='module')
def iiwa():
    return load_scenario(IIWA)


def test_the_draw_stays_in_the_boxes_and_is_seeded(iiwa):
    config = iiwa.config
    draw = urdf_plants.draw(config, iiwa, 50, np.random.default_rng(3))
    plants, est, q0 = draw.plants, draw.estimates, draw.q0
    assert np.all((0.7 <= plants.mass_scale) & (plants.mass_scale <= 1.3))
    assert plants.mass_scale.shape == (50, 7) and np.ptp(plants.mass_scale) > 0.5
    for values, box in ((plants.phi_j, config.phi_j_box), (est.phi_j_hat, config.phi_j_box),
                        (est.phi_hat, config.phi_box)):
        assert all(box.contains(v) for v in values)
    # Each plant's true phi lies in the phi box derived from the mass and length boxes.
    model = config.model
    assert all(config.phi_box.contains(model.phi_values(model.masses * s, phi_j=j))
               for s, j in zip(plants.mass_scale, plants.phi_j))
    np.testing.assert_array_equal(q0, np.tile(iiwa.q0, (50, 1)))
    again = urdf_plants.draw(config, iiwa, 50, np.random.default_rng(3))
    np.testing.assert_array_equal(again.plants.phi_j, plants.phi_j)
    np.testing.assert_array_equal(again.estimates.phi_hat, est.phi_hat)
    other = urdf_plants.draw(config, iiwa, 50, np.random.default_rng(4))
    assert not np.array_equal(other.plants.mass_scale, plants.mass_scale)


def test_a_plant_carries_its_drawn_masses_and_lengths(iiwa):
    """The PyBullet body of a drawn plant has the drawn link masses and tip position."""
    config, model = iiwa.config, iiwa.config.model
    plants = urdf_plants.draw(config, iiwa, 1, np.random.default_rng(5)).plants
    arm = plants.start(model, iiwa.q0[None], iiwa.dt).arms[0]
    masses = [pybullet.getDynamicsInfo(arm.body, j, physicsClientId=arm.client)[0]
              for j in arm.joints]
    np.testing.assert_allclose(masses, model.masses * plants.mass_scale[0], rtol=1e-12)
    q = np.array([0.4, -0.8, 0.3, 1.1, -0.5, 0.9, 0.2])
    for j, value in zip(arm.joints, q):
        pybullet.resetJointState(arm.body, j, value, 0.0, physicsClientId=arm.client)
    np.testing.assert_allclose(arm.end_effector_position(),
                               model.forward_kinematics(q, plants.phi_j[0]), atol=1e-9)


def by_hand(setup, steps):
    """Return the node's loop without DDS: its error norms, peak torques and last estimates."""
    run = pybullet_loop(scenario_arm(setup), setup.config, setup.estimates, setup.dt, steps)
    return (np.linalg.norm(run['e'], axis=1), np.abs(run['tau']).max(axis=0),
            Estimates(run['phi_hat'][-1], run['phi_j_hat'][-1]))


def test_the_nominal_plant_runs_the_nodes_loop(iiwa):
    """
    The YAML's truth, in a chunk beside a drawn plant, gives the by-hand error trace.

    Measured: bit-identical on the 2-core VM (2026-12-15), though the trials' URDF is
    regenerated text without geometry, the client holds two bodies and regulator.step
    runs batched.  Tolerance 1e-12 m: room for a BLAS that orders a batched sum
    differently (rounding 1e-16, grown by the closed loop), far below the 1 mm settle test.
    """
    config = iiwa.config
    nominal = urdf_plants.nominal_draw(config, iiwa)
    drawn = urdf_plants.draw(config, iiwa, 1, np.random.default_rng(1))
    plants = urdf_plants.UrdfPlants(**{**vars(nominal.plants), 'mass_scale': np.vstack(
        [nominal.plants.mass_scale, drawn.plants.mass_scale]), 'phi_j': np.vstack(
        [nominal.plants.phi_j, drawn.plants.phi_j])})
    both = Draw(plants, Estimates(np.vstack([nominal.estimates.phi_hat, drawn.estimates.phi_hat]),
                                  np.vstack([nominal.estimates.phi_j_hat,
                                             drawn.estimates.phi_j_hat])),
                np.vstack([nominal.q0, drawn.q0]))
    errors, peak, end = by_hand(iiwa, 300)
    assert errors[-1] < errors[0] - 0.01          # the arm moved towards x_d
    for steps in (1, 120, 300):
        out = simulate(config, both, iiwa.dt, steps)
        assert out.finite.all()
        np.testing.assert_allclose(out.final[0], errors[steps - 1], rtol=0, atol=1e-12)
        assert out.last_above[0] == steps - 1              # still above 1 mm
    np.testing.assert_allclose(out.peak[0], peak, rtol=1e-12)
    np.testing.assert_allclose(out.estimates.phi_hat[0], end.phi_hat, rtol=1e-12)
    np.testing.assert_allclose(out.estimates.phi_j_hat[0], end.phi_j_hat, rtol=1e-12)


def test_a_nan_is_a_counted_failure_that_spares_the_other_plants(iiwa):
    config = iiwa.config
    draw = urdf_plants.draw(config, iiwa, 2, np.random.default_rng(2))
    alone = simulate(config, draw.take(slice(1, 2)), iiwa.dt, 50)
    q0 = draw.q0.copy()
    q0[0, 3] = np.nan
    bad = Draw(draw.plants, draw.estimates, q0)
    out = simulate(config, bad, iiwa.dt, 50)
    assert out.finite.tolist() == [False, True]
    assert out.final[1] == alone.final[0] and out.last_above[1] == alone.last_above[0]
    with ProcessPoolExecutor(1) as pool:
        figures = evaluate(config, bad, iiwa.dt, 0.05, pool)
    assert figures['nonfinite'] == 1 and np.isnan(figures['settle'][0])
    assert figures['converged'] == 0.0 and np.all(np.isfinite(figures['worst_peak_over_bound']))


def test_executor_chunks_equal_the_in_process_run(iiwa):
    config = iiwa.config
    draw = urdf_plants.draw(config, iiwa, 5, np.random.default_rng(7))
    steps = 101
    local = simulate(config, draw, iiwa.dt, steps)
    with ProcessPoolExecutor(2) as pool:        # pieces of 2, 2 and 1 plants
        pieces = [Piece('pybullet', config, draw.take(sl), iiwa.dt, steps, DixonRegulator,
                        True) for sl in (slice(0, 2), slice(2, 4), slice(4, 5))]
        mapped = list(pool.map(run_piece, pieces))
    for name in ('final', 'last_above', 'peak', 'finite'):
        np.testing.assert_allclose(np.concatenate([getattr(m, name) for m in mapped]),
                                   getattr(local, name), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.concatenate([m.estimates.phi_hat for m in mapped]),
                               local.estimates.phi_hat, rtol=1e-12)
    # tune's own pool (spawned workers, batch/workers.py) gives the same figures.
    with workers.pool() as executor:
        figures = evaluate(config, draw, iiwa.dt, (steps - 1) * iiwa.dt, executor)
    assert figures['nonfinite'] == 0
    np.testing.assert_allclose(figures['worst_peak_over_bound'],
                               (local.peak / torque_bound_per_joint(config)).max(0),
                               rtol=1e-12)


def test_tune_runs_a_urdf_config(tmp_path, monkeypatch, capsys):
    """`tune config/kuka_iiwa.yaml` draws URDF plants; the tuned gains fit the limits."""
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    assert tune.main([IIWA, '--plants', '1', '--holdout', '1', '--duration', '1.05',
                      '--trials', '2']) == 0
    folder = next(p for p in tmp_path.iterdir() if p.is_dir())
    config = load_scenario(str(folder / 'tuned.yaml')).config
    assert np.all(torque_bound_per_joint(config) <= config.effort_limits)
    text = (folder / 'tune.md').read_text()
    assert '| input gains, friction-free |' in text and 'friction,' not in text
    assert ('static Jacobian, tuned gains, gravity estimate at its initial guess, '
            'friction-free |') in text
    assert 'trial 2/2' in capsys.readouterr().err
