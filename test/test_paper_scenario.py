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

"""The Sec. V scenario in the reference simulation: Lyapunov decrease, convergence, bounds."""

from conftest import PAPER, reference_run
import numpy as np
import pytest

FRICTION = 'config/paper_two_link_friction.yaml'


@pytest.fixture
def friction_free(paper_reference):
    """Return the 40 s run, shared with test_dds_loop.py (conftest.py)."""
    return paper_reference


def test_lyapunov_function_never_increases(friction_free):
    _, _, trace, summary = friction_free
    # Round-off allowance: 1e-9 of V(0) (~243) per step; measured max step change ~ -1e-12.
    assert summary['lyapunov_max_increase'] <= 1e-9 * trace['V'][0]
    # V is dominated by the parameter errors (the estimates need not converge to the
    # truth), so it falls by the error and kinetic terms only: about 5 of 243.
    assert trace['V'][-1] < trace['V'][0] - 1.0


def test_error_below_1mm_by_40s(friction_free):
    _, _, trace, summary = friction_free
    assert summary['initial_error_norm'] > 0.9
    assert summary['final_error_norm'] < 1e-3
    assert summary['settle_time_1mm'] is not None and summary['settle_time_1mm'] < 40.0


def test_every_torque_sample_within_the_per_joint_bound(friction_free):
    config, _, trace, summary = friction_free
    bound = np.array(summary['torque_bound_per_joint'])
    assert np.all(np.abs(trace['tau']) <= bound)
    assert np.all(bound <= summary['torque_bound_eq29'])
    assert np.all(bound <= config.effort_limits)


def test_estimates_stay_in_their_boxes(friction_free):
    config, _, trace, summary = friction_free
    assert summary['estimates_in_bounds']
    assert np.all(trace['phi_j_hat'] >= config.phi_j_box.lower)
    assert np.all(trace['phi_j_hat'] <= config.phi_j_box.upper)


def test_static_friction_arm_rests_only_where_friction_holds_the_torque():
    """Dead band (docs/design.md): at rest Y = 0, so -Jhat^T Kp Tanh(e) must be within F_s."""
    # The arm comes to rest for good at 6.75 s (and once before, until 5.70 s).
    config, plant, trace, summary = reference_run(PAPER, FRICTION, duration=10.0)
    at_rest = np.all(trace['qdot'] == 0.0, axis=1)
    stays = at_rest[:-1] & at_rest[1:]             # at rest at k and still at rest at k+1
    starts = at_rest[:-1] & ~at_rest[1:]            # at rest at k, moving at k+1
    tau = trace['tau'][:-1]
    fs = plant.coulomb_friction
    assert stays.sum() > 1000 and starts.sum() >= 1
    assert np.all(np.abs(tau[stays]) <= fs + 1e-9)
    assert np.all(np.any(np.abs(tau[starts]) > fs - 1e-9, axis=1))
    assert summary['lyapunov_max_increase'] <= 1e-9 * trace['V'][0]
    assert summary['estimates_in_bounds']
    # The dead band: the arm is stuck short of the setpoint, yet inside the friction.
    assert at_rest[-1] and summary['final_error_norm'] > 1e-4
