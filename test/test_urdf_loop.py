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

"""The iiwa and the Panda of pybullet_data (7 joints, gravity) regulated to a 3-D point."""

from dataclasses import replace
import os

from adaptive_regulator.core.bounds import torque_bound_per_joint
from adaptive_regulator.core.regulator import Estimates
from adaptive_regulator.nodes import topics
from adaptive_regulator.nodes.regulator_node import RegulatorNode
from adaptive_regulator.tools.commands import reference
from adaptive_regulator.tools.lib.bag_trace import load_trace, read_topics
from adaptive_regulator.tools.lib.dds_run import run_demo
from adaptive_regulator.tools.lib.run_figures import headline, summarize
from adaptive_regulator.tools.lib.scenario import load_scenario
from adaptive_regulator.tools.lib.true_plant import true_terms
from conftest import assert_same_loop, scenario_loop
import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter

IIWA = 'config/kuka_iiwa.yaml'
PANDA = 'config/franka_panda.yaml'
ARMS = {'iiwa': IIWA, 'panda': PANDA}


def test_iiwa_config_starts_20_percent_off_with_the_truth_in_the_boxes():
    setup = load_scenario(IIWA)
    config, est = setup.config, setup.estimates
    model = config.model
    assert (model.n, model.m, model.p, model.p2) == (7, 3, 12, 6)
    truth_j = model.phi_j_values()
    np.testing.assert_allclose(est.phi_j_hat, 1.2 * truth_j, rtol=1e-3)
    np.testing.assert_allclose(est.phi_hat, model.phi_values(0.8 * model.masses,
                                                             phi_j=est.phi_j_hat))
    assert config.phi_j_box.contains(truth_j) and config.phi_box.contains(model.phi_values())
    # The a-priori bound is inside the URDF's effort limits, with the gains of the file.
    assert np.all(torque_bound_per_joint(config) <= model.effort_limits)


def test_panda_config_holds_its_fingers_and_fits_its_limits():
    """The truth, fingers in the hand, lies in the boxes; the tuned bound fits the limits."""
    config = load_scenario(PANDA).config
    model = config.model
    assert (model.n, model.m, model.p, model.p2) == (7, 3, 12, 7)
    assert model.link_names[-1] == 'panda_hand'
    assert model.masses[-1] == pytest.approx(0.81 + 2 * 0.1)     # the hand and its fingers
    assert config.phi_j_box.contains(model.phi_j_values())
    assert config.phi_box.contains(model.phi_values())
    assert np.all(torque_bound_per_joint(config) <= model.effort_limits)


def test_a_mass_box_update_must_hold_the_current_estimates(ros_env):
    """The phi box of a URDF arm is derived from the mass box: it too must hold phi_hat."""
    rclpy.init()
    try:
        node = RegulatorNode(cli_args=['--ros-args', '--params-file', IIWA])
        model = node._reg.config.model
        # As if adaptation had taken the mass estimates to 1.25x (inside [0.7, 1.3]).
        heavy = model.phi_values(1.25 * model.masses, phi_j=node._reg.estimates.phi_j_hat)
        node._reg.estimates = Estimates(heavy, node._reg.estimates.phi_j_hat)
        config, bound = node._reg.config, node._bound.copy()
        result = node.set_parameters([Parameter('mass_scale_upper', value=1.1)])[0]
        assert not result.successful
        assert result.reason.startswith("mass_scale_upper: the controller's current phi_hat")
        assert node._reg.config is config and np.array_equal(node._bound, bound)
        assert node.set_parameters([Parameter('mass_scale_lower', value=0.75)])[0].successful
        assert node._reg.config.phi_box.contains(heavy)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


SPAN = 3.0      # [s] over DDS; the loop without DDS carries the iiwa to its settle


@pytest.mark.dds
@pytest.mark.parametrize('arm', ARMS)
def test_arm_over_dds_is_the_loop_without_dds(arm, ros_env, tmp_path):
    """
    Sample by sample, 7 joints over DDS equal PyBulletArm on the URDF stepped with the law.

    The joint order, the 3-D pose and the URDF's gravity agree along the chain; the settle
    is the next test's.  Measured over 3 s (2026-12-18, the iiwa): at most 3e-13 N m apart
    in torque, 2e-14 in the states and estimates.
    """
    path = ARMS[arm]
    bag = run_demo([path], SPAN, tmp_path, int(os.environ['ROS_DOMAIN_ID']), timeout=240)
    setup = load_scenario(path)
    config, plant = setup.config, setup.plant
    trace = load_trace(bag, config, plant)
    summary = summarize(trace, config)
    alone = scenario_loop(path, duration=SPAN)
    assert trace['samples_dropped'] == 0
    assert trace['answer_lags'].size >= len(trace['t']) - 10 and not trace['answer_lags'].any()
    assert_same_loop(trace, alone)
    # V with PyBullet's M(q): a number, and the true values are there for the plot.
    assert np.isfinite(summary['lyapunov_max_increase']) and 'lyapunov_unavailable' not in summary
    np.testing.assert_allclose(trace['phi_j_true'], config.model.phi_j_values())
    assert summary['estimates_in_bounds']
    bound = torque_bound_per_joint(config)
    commands = np.array([m.data for _, m in read_topics(bag)[topics.COMMANDS]])
    assert len(commands) >= SPAN * 1000
    assert np.all(np.abs(commands) <= bound)


@pytest.mark.parametrize('arm', ARMS)
def test_arm_reaches_a_3d_setpoint(arm):
    """Without DDS (the test above shows it is the same loop): below 1 mm within 8 s."""
    config = load_scenario(ARMS[arm]).config
    summary = summarize(scenario_loop(ARMS[arm], duration=8.0), config)
    print(f'{arm}: {headline(summary)}')
    assert summary['initial_error_norm'] > 0.25
    assert summary['final_error_norm'] < 1e-3
    assert summary['effort_within_bound'] and summary['estimates_in_bounds']


def test_v_needs_the_plant_of_the_controllers_urdf(tmp_path):
    """Where V cannot be computed the summary says why, beside lyapunov_max_increase."""
    setup = load_scenario(IIWA)
    config, plant = setup.config, setup.plant
    other = tmp_path / 'copy.urdf'
    other.write_text(open(plant.urdf_path, encoding='utf-8').read())
    mass, phi, phi_j, why_not = true_terms(config, replace(plant, urdf_path=str(other)),
                                           np.zeros((1, 7)))
    assert mass is None and why_not.endswith(f"is not the controller's {plant.urdf_path}")
    trace = {'t': np.array([0.0, 1.0]), 'e': np.ones((2, 3)), 'tau': np.zeros((2, 7)),
             'phi_hat': np.tile(config.phi_box.lower, (2, 1)),
             'phi_j_hat': np.tile(config.phi_j_box.lower, (2, 1)), 'V_unavailable': why_not}
    summary = summarize(trace, config)
    assert summary['lyapunov_max_increase'] is None
    assert summary['lyapunov_unavailable'] == why_not


def test_reference_simulation_refuses_a_urdf_arm(capsys):
    assert reference.main([IIWA]) == 2
    assert 'urdf_path: the reference simulation has only the analytic planar plant' in \
        capsys.readouterr().err
