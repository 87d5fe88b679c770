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
from adaptive_regulator.tools.lib.bag_trace import load_trace, read_topics
from adaptive_regulator.tools.lib.dds_run import RECORDED, run_demo
from adaptive_regulator.tools.lib.run_figures import summarize
from adaptive_regulator.tools.lib.scenario import load_scenario
from conftest import assert_same_loop, reference_run, scenario_loop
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
    setup = load_scenario(*configs)
    config, plant = setup.config, setup.plant
    trace = load_trace(bag, config, plant)
    return bag, config, trace, summarize(trace, config)


SPAN = 6.0      # [s] over DDS; the loop without DDS carries the scenarios to their settle
SCENARIOS = {'paper': ([BASE], 24.0), 'unknown_tool': ([BASE, TOOL], 21.0)}   # settle 15.9, 17.2 s


@pytest.mark.dds
@pytest.mark.parametrize('name', SCENARIOS)
def test_the_loop_over_dds_is_the_loop_without_dds(ros_env, tmp_path, name):
    """
    Sample by sample, the nodes over DDS equal PyBulletArm stepped with the core law.

    Signs, frames, joint axes, units and the pairing of every state with its command
    agree along the whole chain: a difference anywhere shows in the first steps.
    Measured over 6 s (2026-12-18): at most 2e-12 N m apart in torque and 2e-13 in the
    states and estimates (the node's dt comes from the stamps), within assert_same_loop's
    1e-9.  The settle itself is the next test's, without DDS.
    """
    configs = SCENARIOS[name][0]
    bag, config, trace, dds = loop(tmp_path, configs, SPAN)
    alone = scenario_loop(*configs, duration=SPAN)
    assert trace['samples_dropped'] == 0
    # Every state from state 0 (t = 0) on: the plant starts time only once the recorder
    # acknowledged state 0 (sim_bridge/sim_node.py, await_state0_acks).
    steps = int(SPAN * 1000)
    np.testing.assert_array_equal(np.round(trace['t'] * 1e9), np.arange(steps + 1) * 10**6)
    assert trace['answer_lags'].size >= len(trace['t']) - 10 and not trace['answer_lags'].any()
    assert_same_loop(trace, alone)
    assert dds['initial_error_norm'] > 0.1
    assert dds['lyapunov_max_increase'] <= 1e-9 * trace['V'][0]
    assert dds['estimates_in_bounds']
    # Every command published, not only the ones matched to a sample, is within the bound.
    bound = np.array(dds['torque_bound_per_joint'])
    commands = np.array([m.data for _, m in read_topics(bag)[topics.COMMANDS]])
    assert len(commands) >= steps
    assert np.all(np.abs(commands) <= bound)
    check_bag_with_the_official_reader(bag, config, trace)


@pytest.mark.parametrize('name', SCENARIOS)
def test_the_loop_without_dds_settles_as_the_reference(name, paper_reference):
    """Without DDS, the arm settles below 1 mm as the analytic plant does (within 10 %)."""
    configs, duration = SCENARIOS[name]
    setup = load_scenario(*configs)
    config, plant = setup.config, setup.plant
    alone = summarize(scenario_loop(*configs, duration=duration), config)
    ref = summarize(first(paper_reference[2], duration), paper_reference[0]) \
        if name == 'paper' else reference_run(*configs, duration=duration)[3]
    # The box holds the truth, which for the unknown tool the controller does not know.
    assert config.phi_j_box.contains(plant.true_phi(config.model)[1])
    assert alone['final_error_norm'] < 1e-3
    assert alone['settle_time_1mm'] == pytest.approx(ref['settle_time_1mm'], rel=0.10)
    assert alone['final_error_norm'] == pytest.approx(ref['final_error_norm'], rel=0.10)
    assert alone['effort_within_bound'] and alone['estimates_in_bounds']


def first(trace, seconds):
    """Return ``trace`` cut to its samples up to ``seconds`` (the arrays of one row each)."""
    count = int(np.searchsorted(trace['t'], seconds + 1e-9))
    return {k: v[:count] if isinstance(v, np.ndarray) and len(v) == len(trace['t']) else v
            for k, v in trace.items()}


def check_bag_with_the_official_reader(bag, config, trace):
    """Decode every message of every topic with mcap and mcap-ros2-support; check the markers."""
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    expected = {t['topic_metadata']['name']: t['message_count']
                for t in info['topics_with_message_count']}
    counts, shown = Counter(), {topics.MARKERS: [], topics.PLANT_MARKERS: []}
    with open(bag / info['relative_file_paths'][0], 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            if channel.topic in shown:
                shown[channel.topic].append(decoded)
            elif channel.topic == topics.ROBOT_DESCRIPTION:
                description = decoded.data
    assert set(counts) == set(RECORDED) and dict(counts) == expected
    assert description.startswith('<?xml') and '<robot name="planar_arm">' in description
    # Each marker array shows the state its stamp names (markers go out at 30 Hz, by a timer).
    index = {ns: i for i, ns in enumerate(np.round(trace['t'] * 1e9).astype(np.int64))}
    checked = 0
    for array in shown[topics.MARKERS]:
        markers = {(m.ns, m.id): m for m in array.markers}
        assert sorted(markers) == [('believed', 0), ('believed', 1), ('believed', 2),
                                   ('measured', 0), ('setpoint', 0)]
        i = index.get(topics.stamp_ns(markers['setpoint', 0].header.stamp))
        if i is None:
            continue
        checked += 1
        np.testing.assert_array_equal(xy(markers['setpoint', 0].pose.position), config.setpoint)
        # The measured point: the pose of this state, or of the next if it came first.
        measured = xy(markers['measured', 0].pose.position)
        assert any(np.allclose(measured, trace['x'][j], rtol=0, atol=1e-12)
                   for j in (i, min(i + 1, len(index) - 1)))
        # The believed arm: the chain of the estimates at q, after this state's update.
        believed = np.array([xy(p) for p in markers['believed', 0].points])
        np.testing.assert_allclose(believed, config.model.chain_points(
            trace['q'][i], trace['phi_j_hat'][i]), rtol=0, atol=1e-12)
    for array in shown[topics.PLANT_MARKERS]:
        i = index.get(topics.stamp_ns(array.markers[0].header.stamp))
        if i is not None:
            # The true arm ends at the camera's noise-free pose of the same state.
            checked += 1
            np.testing.assert_allclose(xy(array.markers[0].points[-1]), trace['x'][i],
                                       rtol=0, atol=1e-12)
    assert checked > SPAN * 30          # most of both nodes' arrays, at 30 Hz


def xy(point):
    """Return a Point's x and y (the planar arm's task space)."""
    return np.array([point.x, point.y])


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
