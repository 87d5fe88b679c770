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

"""The compiled engine (tools/engine.py) against the regulator.step path on the same plants."""

from dataclasses import replace

from adaptive_regulator.core.regulator import DixonRegulator, Estimates
from adaptive_regulator.tools import engine, families, montecarlo
from adaptive_regulator.tools.scenario import load_scenario
import numpy as np
import pytest


@pytest.fixture(scope='module')
def paper():
    config, _, plant, _, _, dt, *_ = load_scenario('config/paper_two_link.yaml')
    engine.warm_up()
    return config.with_setpoint(montecarlo.SETPOINT), plant.link_masses, dt


def both(config, plants, est, q0, dt, steps):
    ref = montecarlo.run_chunk(DixonRegulator(config, est), plants, q0, dt, steps)
    return ref, engine.run_chunk(config, plants, est, q0, dt, steps)


@pytest.mark.parametrize('friction', [True, False])
def test_final_error_after_2_s_within_1e_9_m(paper, friction):
    config, masses, dt = paper
    plants, est, q0, _ = montecarlo.draw(config, masses, 64, np.random.default_rng(3), friction)
    ref, out = both(config, plants, est, q0, dt, 2001)
    assert np.abs(out[0] - ref[0]).max() <= 1e-9
    np.testing.assert_allclose(out[2], ref[2], rtol=0, atol=1e-9)      # peak |tau|
    assert out[3].all() and ref[3].all()
    # The final estimates against an independent batched run of the core.
    reg = DixonRegulator(config, est)
    q, qdot = q0.copy(), np.zeros_like(q0)
    for k in range(2001):
        q, qdot, _, _ = montecarlo.advance(reg, plants, q, qdot, dt, first=k == 0)
    np.testing.assert_allclose(out[4].phi_hat, reg.estimates.phi_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out[4].phi_j_hat, reg.estimates.phi_j_hat, rtol=0, atol=1e-9)


def test_same_settle_index_over_20_s(paper):
    """100 plants, so that >= 99.9 % means every one."""
    config, masses, dt = paper
    # Gains that settle most plants within 20 s (the paper's settle few), so the index is
    # a real time and not mostly -1 / the last step.
    config = replace(config, kv=np.array([20.0, 5.0]), epsilon=0.2,
                     gamma_dynamic=np.array([30.0, 30.0]), gamma_kinematic=np.array([1e-6, 1e-6]))
    plants, est, q0, _ = montecarlo.draw(config, masses, 100, np.random.default_rng(4), False)
    ref, out = both(config, plants, est, q0, dt, 20001)
    same = out[1] == ref[1]
    assert same.mean() >= 0.999, np.flatnonzero(~same)
    settled = ref[1] < 20001 - 1000
    assert 0.5 < settled.mean()         # the check compares real settle times


def test_smooth_sign_and_a_diverging_plant(paper):
    config, masses, dt = paper
    config = replace(config, sign_smoothing=0.01)
    plants, est, q0, _ = montecarlo.draw(config, masses, 16, np.random.default_rng(5))
    m = plants.masses.copy()
    m[[2, 9]] = 1e-200                   # det M underflows to 0 (test_montecarlo)
    plants = montecarlo.TwoLinkBatch(plants.lengths, m, plants.coulomb_friction)
    ref, out = both(config, plants, est, q0, dt, 301)
    np.testing.assert_array_equal(out[3], ref[3])
    np.testing.assert_array_equal(np.flatnonzero(~out[3]), [2, 9])
    good = out[3]
    assert np.abs(out[0][good] - ref[0][good]).max() <= 1e-9


def test_run_with_the_compiled_engine_equals_the_numpy_run(paper):
    config, masses, dt = paper
    plants, est, q0, _ = montecarlo.draw(config, masses, 40, np.random.default_rng(6))
    a = montecarlo.run(config, plants, est, q0, dt, 1.0, 16)
    b = montecarlo.run(config, plants, est, q0, dt, 1.0, 16, engine='compiled')
    np.testing.assert_allclose(b.final, a.final, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(np.isnan(b.settle), np.isnan(a.settle))
    np.testing.assert_allclose(b.worst, a.worst, rtol=1e-9)
    with pytest.raises(ValueError, match='compiled engine'):
        montecarlo.run(config, plants, est, q0, dt, 0.1, 16, engine='compiled',
                       controller_class=type('Other', (DixonRegulator,), {}))
    assert isinstance(est, Estimates)


@pytest.mark.parametrize('name', sorted(families.FAMILIES))
def test_each_family_matches_the_regulator_step_path(paper, name):
    """Turned camera, bent tool (phi_J = [a, b]), wide box, per-plant x_d: the same 2 s."""
    config, masses, dt = paper
    fam = families.FAMILIES[name]
    sim_lengths = np.array([1.8, 0.81])
    base = replace(config, gamma_kinematic=np.array([0.5, 0.2]))    # the b terms move
    cfg = families.controller_config(base, fam, sim_lengths)
    plants, est, q0, _ = montecarlo.draw(base, masses, 24, np.random.default_rng(11),
                                         fam=fam, sim_lengths=sim_lengths)
    assert cfg.phi_j_box.contains(est.phi_j_hat)
    if plants.kinematics is not None:
        assert cfg.phi_j_box.contains(plants.kinematics)
    ref = montecarlo.run_chunk(DixonRegulator(montecarlo.at_setpoints(cfg, plants), est),
                               plants, q0, dt, 2001)
    out = engine.run_chunk(cfg, plants, est, q0, dt, 2001)
    assert np.abs(out[0] - ref[0]).max() <= 1e-9
    np.testing.assert_allclose(out[2], ref[2], rtol=0, atol=1e-9)
    assert out[4].phi_j_hat.shape == est.phi_j_hat.shape == (24, cfg.model.p2)
