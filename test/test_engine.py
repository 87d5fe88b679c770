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

"""The compiled engine (batch/compiled.py) against the regulator.step path on the same plants."""

from dataclasses import replace

from adaptive_regulator.batch import compiled as engine, families, two_link
from adaptive_regulator.batch.draws import Draw
from adaptive_regulator.batch.simulate import simulate
from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.core.regulator import DixonRegulator, step
from adaptive_regulator.tools.lib.scenario import load_scenario
import numpy as np
import pytest


@pytest.fixture(scope='module')
def paper():
    setup = load_scenario('config/paper_two_link.yaml')
    engine.warm_up()
    return setup.config.with_setpoint(two_link.SETPOINT), setup.plant.link_masses, setup.dt


def both(config, draw, dt, steps):
    """Return the BatchResults of the numpy (regulator.step) and the compiled engine."""
    return (simulate(config, draw, dt, steps, 'numpy'),
            simulate(config, draw, dt, steps, 'compiled'))


@pytest.mark.parametrize('friction', [True, False])
def test_final_error_after_2_s_within_1e_9_m(paper, friction):
    config, masses, dt = paper
    draw, _ = two_link.draw(config, masses, 64, np.random.default_rng(3), friction)
    ref, out = both(config, draw, dt, 2001)
    assert np.abs(out.final - ref.final).max() <= 1e-9
    np.testing.assert_allclose(out.peak, ref.peak, rtol=0, atol=1e-9)
    assert out.finite.all() and ref.finite.all()
    # The final estimates against a loop written here from the core's step and the plant's.
    est, plants = draw.estimates, draw.plants
    q, qdot = draw.q0.copy(), np.zeros_like(draw.q0)
    for k in range(2001):
        x = config.model.forward_kinematics(q, plants.lengths)
        est, tau, _ = step(config, est, q, qdot, x, 0.0 if k == 0 else dt)
        q, qdot = plants.step(q, qdot, tau, dt)
    np.testing.assert_allclose(out.estimates.phi_hat, est.phi_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.estimates.phi_j_hat, est.phi_j_hat, rtol=0, atol=1e-9)
    assert np.abs(est.phi_hat - draw.estimates.phi_hat).max() > 1e-3   # the estimates moved


def test_same_settle_index_over_20_s(paper):
    """100 plants, so that >= 99.9 % means every one."""
    config, masses, dt = paper
    # Gains that settle most plants within 20 s (the paper's settle few), so the index is
    # a real time and not mostly -1 / the last step.
    config = replace(config, kv=np.array([20.0, 5.0]), epsilon=0.2,
                     gamma_dynamic=np.array([30.0, 30.0]), gamma_kinematic=np.array([1e-6, 1e-6]))
    draw, _ = two_link.draw(config, masses, 100, np.random.default_rng(4), False)
    ref, out = both(config, draw, dt, 20001)
    same = out.last_above == ref.last_above
    assert same.mean() >= 0.999, np.flatnonzero(~same)
    settled = ref.last_above < 20001 - 1000
    assert 0.5 < settled.mean()         # the check compares real settle times


def test_smooth_sign_and_a_diverging_plant(paper):
    config, masses, dt = paper
    config = replace(config, sign_smoothing=0.01)
    draw, _ = two_link.draw(config, masses, 16, np.random.default_rng(5))
    plants = draw.plants
    m = plants.masses.copy()
    m[[2, 9]] = 1e-200                   # det M underflows to 0 (test_montecarlo)
    draw = Draw(two_link.TwoLinkBatch(plants.lengths, m, plants.coulomb_friction),
                draw.estimates, draw.q0)
    ref, out = both(config, draw, dt, 301)
    np.testing.assert_array_equal(out.finite, ref.finite)
    np.testing.assert_array_equal(np.flatnonzero(~out.finite), [2, 9])
    good = out.finite
    assert np.abs(out.final[good] - ref.final[good]).max() <= 1e-9


def test_the_compiled_engine_refuses_another_controller(paper):
    config, masses, dt = paper
    draw, _ = two_link.draw(config, masses, 4, np.random.default_rng(6))
    other = type('Other', (DixonRegulator,), {})
    with pytest.raises(ConfigError, match='compiled engine runs DixonRegulator only'):
        simulate(config, draw, dt, 10, 'compiled', controller=other)
    assert simulate(config, draw, dt, 10, controller=other).finite.all()    # numpy runs it


@pytest.mark.parametrize('name', sorted(families.FAMILIES))
def test_each_family_matches_the_regulator_step_path(paper, name):
    """Turned camera, bent tool (phi_J = [a, b]), wide box, per-plant x_d: the same 2 s."""
    config, masses, dt = paper
    fam = families.FAMILIES[name]
    sim_lengths = np.array([1.8, 0.81])
    base = replace(config, gamma_kinematic=np.array([0.5, 0.2]))    # the b terms move
    cfg = families.controller_config(base, fam, sim_lengths)
    draw, _ = two_link.draw(base, masses, 24, np.random.default_rng(11), fam=fam,
                            sim_lengths=sim_lengths)
    assert cfg.phi_j_box.contains(draw.estimates.phi_j_hat)
    if draw.plants.kinematics is not None:
        assert cfg.phi_j_box.contains(draw.plants.kinematics)
    ref, out = both(cfg, draw, dt, 2001)
    assert np.abs(out.final - ref.final).max() <= 1e-9
    np.testing.assert_allclose(out.peak, ref.peak, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.estimates.phi_j_hat, ref.estimates.phi_j_hat, rtol=0,
                               atol=1e-9)
