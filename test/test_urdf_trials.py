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

from adaptive_regulator.core.bounds import torque_bound_per_joint
from adaptive_regulator.core.regulator import Estimates
from adaptive_regulator.tools import tune, urdf_trials, workers
from adaptive_regulator.tools.scenario import load_scenario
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
    plants, est, q0 = urdf_trials.draw(config, iiwa, 50, np.random.default_rng(3))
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
    again = urdf_trials.draw(config, iiwa, 50, np.random.default_rng(3))
    np.testing.assert_array_equal(again[0].phi_j, plants.phi_j)
    np.testing.assert_array_equal(again[1].phi_hat, est.phi_hat)
    other = urdf_trials.draw(config, iiwa, 50, np.random.default_rng(4))
    assert not np.array_equal(other[0].mass_scale, plants.mass_scale)


def test_a_plant_carries_its_drawn_masses_and_lengths(iiwa):
    """The PyBullet body of a drawn plant has the drawn link masses and tip position."""
    config, model = iiwa.config, iiwa.config.model
    plants, _, _ = urdf_trials.draw(config, iiwa, 1, np.random.default_rng(5))
    arm = urdf_trials._load(plants, iiwa.q0[None], iiwa.dt, urdf_trials._client())[0]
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
    nominal, est, q0 = urdf_trials.nominal_draw(config, iiwa)
    drawn = urdf_trials.draw(config, iiwa, 1, np.random.default_rng(1))
    plants = urdf_trials.UrdfPlants(**{**vars(nominal), 'mass_scale': np.vstack(
        [nominal.mass_scale, drawn[0].mass_scale]), 'phi_j': np.vstack([nominal.phi_j,
                                                                        drawn[0].phi_j])})
    both = Estimates(np.vstack([est.phi_hat, drawn[1].phi_hat]),
                     np.vstack([est.phi_j_hat, drawn[1].phi_j_hat]))
    errors, peak, end = by_hand(iiwa, 300)
    assert errors[-1] < errors[0] - 0.01          # the arm moved towards x_d
    for steps in (1, 120, 300):
        final, last, top, finite, ends = urdf_trials.run_chunk(
            config, plants, both, np.vstack([q0, drawn[2]]), iiwa.dt, steps)
        assert finite.all()
        np.testing.assert_allclose(final[0], errors[steps - 1], rtol=0, atol=1e-12)
        assert last[0] == steps - 1              # still above 1 mm
    np.testing.assert_allclose(top[0], peak, rtol=1e-12)
    np.testing.assert_allclose(ends.phi_hat[0], end.phi_hat, rtol=1e-12)
    np.testing.assert_allclose(ends.phi_j_hat[0], end.phi_j_hat, rtol=1e-12)


def test_a_nan_is_a_counted_failure_that_spares_the_other_plants(iiwa):
    config = iiwa.config
    plants, est, q0 = urdf_trials.draw(config, iiwa, 2, np.random.default_rng(2))
    alone = urdf_trials.run_chunk(config, plants[1:], Estimates(est.phi_hat[1:],
                                                                est.phi_j_hat[1:]),
                                  q0[1:], iiwa.dt, 50)
    q0 = q0.copy()
    q0[0, 3] = np.nan
    final, last, peak, finite, _ = urdf_trials.run_chunk(config, plants, est, q0, iiwa.dt, 50)
    assert finite.tolist() == [False, True]
    assert final[1] == alone[0][0] and last[1] == alone[1][0]
    with ProcessPoolExecutor(1) as pool:
        figures = tune.evaluate(config, (plants, est, q0), iiwa.dt, 0.05, pool)
    assert figures['nonfinite'] == 1 and np.isnan(figures['settle'][0])
    assert figures['converged'] == 0.0 and np.all(np.isfinite(figures['worst_peak_over_bound']))


def test_executor_chunks_equal_the_in_process_run(iiwa):
    config = iiwa.config
    plants, est, q0 = urdf_trials.draw(config, iiwa, 5, np.random.default_rng(7))
    steps = 101
    local = urdf_trials.run_chunk(config, plants, est, q0, iiwa.dt, steps)
    with ProcessPoolExecutor(2) as pool:
        mapped = urdf_trials.run(config, plants, est, q0, iiwa.dt, steps, pool, chunk=2)
    for a, b in zip(local[:4], mapped[:4]):
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(mapped[4].phi_hat, local[4].phi_hat, rtol=1e-12)
    # tune's own pool (spawned workers, tools/workers.py) gives the same figures.
    with workers.pool() as executor:
        figures = tune.evaluate(config, (plants, est, q0), iiwa.dt, (steps - 1) * iiwa.dt,
                                executor)
    assert figures['nonfinite'] == 0
    np.testing.assert_allclose(figures['worst_peak_over_bound'],
                               (local[2] / torque_bound_per_joint(config)).max(0),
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
