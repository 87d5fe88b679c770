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

"""Learned estimates survive a controller restart; a bad file stops the start, loudly."""

from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.core.regulator import Estimates
from adaptive_regulator.nodes import cdr, estimates_file
from adaptive_regulator.nodes.regulator_node import RegulatorNode
from adaptive_regulator.tools.lib.scenario import load_scenario
import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter

PARAMS = 'config/paper_two_link.yaml'


def test_round_trip_is_atomic_and_exact(tmp_path):
    config = load_scenario(PARAMS).config
    path = tmp_path / 'est.json'
    assert estimates_file.load(path, config) is None
    learned = Estimates(np.array([0.3, 0.1]), np.array([1.234567890123, 0.5]))
    estimates_file.save(path, learned)
    estimates_file.save(path, learned)                  # replaces, leaves no temporary file
    assert [p.name for p in tmp_path.iterdir()] == ['est.json']
    loaded = estimates_file.load(path, config)
    np.testing.assert_array_equal(loaded.phi_j_hat, learned.phi_j_hat)
    np.testing.assert_array_equal(loaded.phi_hat, learned.phi_hat)


@pytest.mark.parametrize('content', ['{"phi_hat": [0.1, 0.1]', '{"phi_hat": [0.1, 0.1]}',
                                     '{"phi_hat": [0.1, 0.1], "phi_j_hat": [9.0, 0.5]}',
                                     '{"phi_hat": [0.1], "phi_j_hat": [1.0, 0.5]}'])
def test_a_bad_file_names_estimates_file(tmp_path, content):
    config = load_scenario(PARAMS).config
    path = tmp_path / 'est.json'
    path.write_text(content)
    with pytest.raises(ConfigError, match='^estimates_file:'):
        estimates_file.load(path, config)


def test_a_restarted_controller_starts_from_what_the_last_one_learned(ros_env, tmp_path):
    path = str(tmp_path / 'est.json')
    args = {'cli_args': ['--ros-args', '--params-file', PARAMS],
            'parameter_overrides': [Parameter('estimates_file', value=path)]}
    rclpy.init()
    try:
        first = RegulatorNode(**args)
        first._on_pose(cdr.PoseSample(0, 0, 'world', (2.39, 0.86, 0.0)))
        for k in range(50):                             # 50 ms of moving, adapting
            first._on_joint_state(cdr.JointStateSample(
                0, k * 1_000_000, ('joint1', 'joint2'), np.array([0.5, -0.5]),
                np.array([0.3, -0.2])))
        learned = first._reg.estimates.copy()
        first.destroy_node()                            # saves
        second = RegulatorNode(**args)
        np.testing.assert_array_equal(second._reg.estimates.phi_j_hat, learned.phi_j_hat)
        initial = load_scenario(PARAMS).estimates
        assert not np.array_equal(learned.phi_j_hat, initial.phi_j_hat)
        second.destroy_node()
    finally:
        rclpy.try_shutdown()
