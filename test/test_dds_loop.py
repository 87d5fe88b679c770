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

"""End to end over DDS: PyBullet plant and controller as separate processes, in lockstep."""

import os
import re
import time

from adaptive_regulator.nodes import topics
from adaptive_regulator.tools.analysis import summarize
from adaptive_regulator.tools.bag_analysis import load_trace, read_topics
from adaptive_regulator.tools.demo import run_demo
from adaptive_regulator.tools.reference import simulate
from adaptive_regulator.tools.scenario import load_scenario
import numpy as np
import pytest
import yaml

BASE = 'config/paper_two_link.yaml'
TOOL = 'config/unknown_tool_length.yaml'


def loop_and_reference(tmp_path, configs, duration):
    """Run the DDS loop and the reference simulation on the same YAML; return both."""
    bag = run_demo(configs, duration, tmp_path, int(os.environ['ROS_DOMAIN_ID']),
                   timeout=60 + 10 * duration)
    config, est, plant, q0, qdot0, dt, *_ = load_scenario(*configs)
    trace = load_trace(bag, config, plant)
    reference = summarize(simulate(config, est, plant, q0, qdot0, dt, duration), config)
    return bag, config, trace, summarize(trace, config), reference


@pytest.mark.dds
def test_paper_scenario_over_dds_matches_the_reference(ros_env, tmp_path):
    bag, config, trace, dds, ref = loop_and_reference(tmp_path, [BASE], 40.0)
    assert trace['samples_dropped'] == 0
    assert trace['answer_lags'].size >= len(trace['t']) - 10 and not trace['answer_lags'].any()
    assert dds['duration_s'] == pytest.approx(40.0, abs=2e-3)
    assert dds['final_error_norm'] < 1e-3
    # Signs, frames, joint axes and units agree along the whole chain.
    assert dds['final_error_norm'] == pytest.approx(ref['final_error_norm'], rel=0.10)
    assert dds['settle_time_1mm'] == pytest.approx(ref['settle_time_1mm'], rel=0.10)
    assert dds['lyapunov_max_increase'] <= 1e-9 * trace['V'][0]
    assert dds['estimates_in_bounds']
    # Every command published, not only the ones matched to a sample, is within the bound.
    bound = np.array(dds['torque_bound_per_joint'])
    commands = np.array([m.data for _, m in read_topics(bag)[topics.COMMANDS]])
    assert len(commands) >= 40_000
    assert np.all(np.abs(commands) <= bound)


@pytest.mark.dds
def test_unknown_tool_length_still_converges(ros_env, tmp_path):
    _, config, trace, dds, ref = loop_and_reference(tmp_path, [BASE, TOOL], 25.0)
    assert config.phi_j_box.contains(np.array([1.8, 0.972]))   # the box holds the truth
    assert dds['initial_error_norm'] > 0.1
    assert dds['final_error_norm'] < 1e-3
    assert dds['effort_within_bound']
    assert dds['settle_time_1mm'] == pytest.approx(ref['settle_time_1mm'], rel=0.10)


@pytest.mark.dds
def test_an_early_exit_ends_the_demo_within_2_s_with_the_reason(ros_env, tmp_path):
    """The controller refuses to start (bound above the limits): the demo stops at once."""
    low = tmp_path / 'low_limits.yaml'
    low.write_text(yaml.safe_dump({'regulator': {'ros__parameters': {
        'effort_limits': [100.0, 100.0]}}}))
    with pytest.raises(RuntimeError) as err:
        run_demo([BASE, str(low)], 40.0, tmp_path, int(os.environ['ROS_DOMAIN_ID']),
                 timeout=400)
    ended = time.time()
    message = str(err.value)
    assert 'controller exited with code 2' in message
    assert 'effort_limits: the a-priori torque bound exceeds the limits' in message
    # The controller's FATAL line carries its wall-clock stamp: the demo ended within 2 s.
    fatal = float(re.search(r'\[FATAL\] \[(\d+\.\d+)\]', message).group(1))
    assert 0 <= ended - fatal < 2.0
