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

from collections import Counter
import os
import re
import time

from adaptive_regulator.nodes import topics
from adaptive_regulator.tools.analysis import summarize
from adaptive_regulator.tools.bag_analysis import load_trace, read_topics
from adaptive_regulator.tools.demo import RECORDED, run_demo
from adaptive_regulator.tools.scenario import load_scenario
from conftest import reference_run
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
import yaml

BASE = 'config/paper_two_link.yaml'
TOOL = 'config/unknown_tool_length.yaml'


def loop(tmp_path, configs, duration):
    """Run the DDS loop on the YAML; return the bag, config, trace and summary."""
    bag = run_demo(configs, duration, tmp_path, int(os.environ['ROS_DOMAIN_ID']),
                   timeout=60 + 10 * duration)
    config, _, plant, *_ = load_scenario(*configs)
    trace = load_trace(bag, config, plant)
    return bag, config, trace, summarize(trace, config)


SPAN = 24.0     # [s] the paper scenario settles at 15.9 s; make demo runs the 40 s


def first(trace, seconds):
    """Return ``trace`` cut to its samples up to ``seconds`` (the arrays of one row each)."""
    count = int(np.searchsorted(trace['t'], seconds + 1e-9))
    return {k: v[:count] if isinstance(v, np.ndarray) and len(v) == len(trace['t']) else v
            for k, v in trace.items()}


@pytest.mark.dds
def test_paper_scenario_over_dds_matches_the_reference(ros_env, tmp_path, paper_reference):
    bag, config, trace, dds = loop(tmp_path, [BASE], SPAN)
    ref = summarize(first(paper_reference[2], SPAN), paper_reference[0])
    assert trace['samples_dropped'] == 0
    # Every state from state 0 (t = 0) on: the plant starts time only once the recorder
    # acknowledged state 0 (sim_bridge/sim_node.py, await_state0_acks).
    steps = int(SPAN * 1000)
    np.testing.assert_array_equal(np.round(trace['t'] * 1e9), np.arange(steps + 1) * 10**6)
    assert trace['answer_lags'].size >= len(trace['t']) - 10 and not trace['answer_lags'].any()
    assert dds['duration_s'] == pytest.approx(SPAN, abs=2e-3)
    assert dds['final_error_norm'] < 1e-3
    # Signs, frames, joint axes and units agree along the whole chain.
    assert dds['final_error_norm'] == pytest.approx(ref['final_error_norm'], rel=0.10)
    assert dds['settle_time_1mm'] == pytest.approx(ref['settle_time_1mm'], rel=0.10)
    assert dds['lyapunov_max_increase'] <= 1e-9 * trace['V'][0]
    assert dds['estimates_in_bounds']
    # Every command published, not only the ones matched to a sample, is within the bound.
    bound = np.array(dds['torque_bound_per_joint'])
    commands = np.array([m.data for _, m in read_topics(bag)[topics.COMMANDS]])
    assert len(commands) >= steps
    assert np.all(np.abs(commands) <= bound)


@pytest.mark.dds
def test_unknown_tool_length_still_converges(ros_env, tmp_path):
    bag, config, trace, dds = loop(tmp_path, [BASE, TOOL], 21.0)     # settles at 17.2 s
    ref = reference_run(BASE, TOOL, duration=21.0)[3]
    assert config.phi_j_box.contains(np.array([1.8, 0.972]))   # the box holds the truth
    assert dds['initial_error_norm'] > 0.1
    assert dds['final_error_norm'] < 1e-3
    assert dds['effort_within_bound']
    assert dds['settle_time_1mm'] == pytest.approx(ref['settle_time_1mm'], rel=0.10)
    check_bag_with_the_official_reader(bag, config, trace)


def check_bag_with_the_official_reader(bag, config, trace):
    """Decode every message of every topic with mcap and mcap-ros2-support; check the markers."""
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    expected = {t['topic_metadata']['name']: t['message_count']
                for t in info['topics_with_message_count']}
    counts, last = Counter(), {}
    with open(bag / info['relative_file_paths'][0], 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            last[channel.topic] = decoded
    assert set(counts) == set(RECORDED) and dict(counts) == expected
    assert last[topics.ROBOT_DESCRIPTION].data.startswith('<?xml')
    assert '<robot name="planar_arm">' in last[topics.ROBOT_DESCRIPTION].data
    shown = {(m.ns, m.id): m for m in last[topics.MARKERS].markers}
    assert sorted(shown) == [('believed', 0), ('believed', 1), ('believed', 2),
                             ('measured', 0), ('setpoint', 0)]
    position = shown['setpoint', 0].pose.position
    np.testing.assert_array_equal([position.x, position.y], config.setpoint)
    measured = shown['measured', 0].pose.position
    assert np.hypot(*(np.array([measured.x, measured.y]) - config.setpoint)) < 1e-3
    # The believed arm's links are the final estimates (they barely move at the end).
    believed = np.array([[p.x, p.y] for p in shown['believed', 0].points])
    np.testing.assert_allclose(np.linalg.norm(np.diff(believed, axis=0), axis=1),
                               trace['phi_j_hat'][-1], rtol=1e-3)
    # The true arm ends at the measured end effector (a noise-free pose, the arm at rest).
    true = last[topics.PLANT_MARKERS].markers[0].points
    np.testing.assert_allclose([true[-1].x, true[-1].y], [measured.x, measured.y], atol=1e-4)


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
