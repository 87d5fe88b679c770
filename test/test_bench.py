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

"""The bench command writes every figure the issue names; its profile reader is exact."""

import json
import os
from pathlib import Path

from adaptive_regulator.tools.dev import bench
from adaptive_regulator.tools.dev.bench_profile import py_spy, self_time, UNREADABLE
import numpy as np
import pytest
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.task import Future
from sim_bridge.sim_node import COST_PARTS
from std_msgs.msg import String

# The keys bench.json must hold (dotted: nested).
REQUIRED = ('echo.rtt_p50_us', 'echo.rtt_p99_us', 'loop.rtt_p50_us', 'loop.rtt_p99_us',
            'loop.ratio_p50', 'loop.ratio_p99', 'core_compute_p50_us', 'callback_p50_us',
            'lockstep_rtf', 'reference_steps_per_s', 'plant_steps_per_s',
            'plant_steps_per_s_workers', 'plant_steps_per_s_numpy', 'engine_warm_up_s',
            'urdf_plant_steps_per_s', 'urdf_bare_pybullet_plant_steps_per_s')


def _run_bench(processes, tmp_path, *args, timeout=300):
    """Run the bench command in its own session; return (exit code, output, run folder)."""
    tmp_path.mkdir(exist_ok=True)
    env = {**processes.env, 'ADAPTIVE_REGULATOR_RUNS': str(tmp_path)}
    proc = processes.python('-m', 'adaptive_regulator.tools.dev.bench', *args, '--domain-id',
                            processes.env['ROS_DOMAIN_ID'], env=env)
    out, _ = proc.communicate(timeout=timeout)
    folders = list(tmp_path.iterdir())
    return proc.returncode, out, folders[0] if len(folders) == 1 else None


def _get(result, dotted):
    for key in dotted.split('.'):
        result = result[key]
    return result


SLOW_CONTROLLER = """
import sys
import time

from adaptive_regulator.nodes.regulator_node import RegulatorNode
from adaptive_regulator.nodes.spin import spin_node


class SlowRegulator(RegulatorNode):
    def _on_joint_state(self, msg):
        time.sleep(DELAY)
        super()._on_joint_state(msg)


sys.exit(spin_node(SlowRegulator, 'regulator', sys.argv))
"""
# [s] added to every joint-state callback of the slowed controller.
DELAY = 0.0005


def test_bench_writes_every_figure_and_sees_a_slowed_controller(processes, tmp_path):
    """A controller that sleeps 0.5 ms per state shows as lockstep steps of >= 0.5 ms."""
    (tmp_path / 'slow_regulator.py').write_text(f'DELAY = {DELAY}\n' + SLOW_CONTROLLER)
    processes.env['PYTHONPATH'] = os.pathsep.join(
        [str(tmp_path)] + [p for p in [os.environ.get('PYTHONPATH')] if p])
    runs = tmp_path / 'runs'
    code, out, folder = _run_bench(processes, runs, '--seconds', '1',
                                   '--controller', 'slow_regulator')
    assert code == 0, out
    result = json.loads((folder / 'bench.json').read_text())
    for key in REQUIRED:
        assert _get(result, key) > 0, key
    assert result['echo']['samples'] > 100 and result['loop']['samples'] > 100
    # Lockstep pairs every command with its state: each step takes at least the sleep.
    # (Not against the echo's step: the loops are bistable, an echo run can be the slower.)
    steps = result['lockstep']
    assert steps['controller']['wall_us_per_step'] >= DELAY * 1e6
    # Not the real-time round trip: on a loaded machine the echo can be the slower peer.
    for rate in bench.RATES:
        for peer in ('echo', 'loop'):
            figures = result['realtime'][str(rate)][peer]
            assert 0 <= figures['missed'] <= figures['states'] > 0, (rate, peer)
    assert (folder / 'bench.md').read_text() in out                # the table is printed


def test_bench_with_the_iiwa_prints_every_figure_of_every_stage(processes, tmp_path):
    """With --config: each stage's misses, round trips, answer lag and plant costs, finite."""
    code, out, folder = _run_bench(processes, tmp_path / 'runs', '--config',
                                   'config/kuka_iiwa.yaml', '--seconds', '1', timeout=600)
    assert code == 0, out
    arm = json.loads((folder / 'bench.json').read_text())['arms']['config/kuka_iiwa.yaml']
    stages = [arm['realtime'][str(rate)][peer] for rate in bench.RATES
              for peer in ('echo', 'loop')]
    # The iiwa's wrist gains are unstable at 250 Hz (kv dt / M_77 = 1.6, and a period of
    # delay): that stage's plant may stop (its wrist too fast), which the table says; no
    # other's may.
    if 'stopped_at_s' in stages[-1]:
        assert 0 < stages.pop()['stopped_at_s'] < 10 and '| 250 Hz, loop | the plant stopped ' \
            'at t = ' in out
    stages += list(arm['lockstep'].values())
    for figures in stages[:-2]:
        assert 0 <= figures['missed'] <= figures['states'] > 0
        assert 0 < figures['rtt_p50_us'] <= figures['rtt_p99_us'] < np.inf
        assert figures['answer_lag_max'] >= 0 and 0 <= figures['late_share'] <= 1
    for figures in stages:
        costs = figures['plant_cost_us']
        assert set(costs) == set(COST_PARTS) and all(np.isfinite(list(costs.values())))
        assert costs['physics'] > 0 and costs['joint_states'] > 0
    assert 0 < arm['callback_p50_us'] <= arm['callback_p99_us'] < np.inf
    assert 0 < arm['recorder']['cpu_share'] < 2 and arm['recorder']['states'] > 0
    text = (folder / 'bench.md').read_text()
    assert text in out and '| 250 Hz, loop |' in text and 'recorder at 1000 Hz' in text
    assert 'nan' not in text and 'inf' not in text


def test_bench_refuses_a_config_that_does_not_exist(processes, tmp_path):
    code, out, folder = _run_bench(processes, tmp_path / 'runs', '--config', 'nowhere.yaml')
    assert code == 2 and "no file 'nowhere.yaml'" in out and 'Traceback' not in out
    assert folder is None


def test_pair_answers_pairs_by_the_stamp_named_not_by_arrival():
    """A peer one state behind: each command arrives after the next state, naming the last."""
    sent = [(0, 0.0), (1, 1.0), (2, 2.0), (3, 3.0), (4, 4.0)]    # (stamp, time) of each state
    arrived = [(0, 1.2), (1, 1.5), (2, 2.3), (2, 2.4), (None, 3.1), (9, 3.2)]
    rtt, misses = bench.pair_answers(sent, arrived)
    # State 0 answered at 1.2 s (after state 1 went out: missed), 1 and 2 in time (2's first
    # answer counts), 3 never (the bare and the unknown commands answer nothing), 4 is last.
    np.testing.assert_allclose(rtt, [1.2e6, 0.5e6, 0.3e6])
    # State 0's answer came after state 1 went out (a lag of 1), the others before the next.
    assert misses == {'states': 4, 'missed': 2, 'unanswered': 1, 'missed_share': 0.5,
                      'answer_lag_max': 1, 'late_share': 1 / 3}


FOLDED = '\n'.join([
    # 3 samples in spin_node itself (rclpy's executor in C++), 2 in publish on two lines
    # (line numbers do not split a function), 1 in a frozen module.
    'main (a.py:1);spin_node (node_main.py:54) 3',
    'main (a.py:1);spin_node (node_main.py:54);Publisher.publish (rclpy/publisher.py:70) 1',
    'main (a.py:1);spin_node (node_main.py:54);Publisher.publish (rclpy/publisher.py:68) 1',
    'main (a.py:1);_find_and_load (<frozen importlib._bootstrap>:1176) 1',
    # A leaf read while it changed (non-blocking sampling): source text, newlines and all.
    'main (a.py:1);# Unless required by applicable law or agreed to in writing, software',
    ' (LICENSE-2.0',
    ':-1237538389) 1',
    ''])


@pytest.fixture
def probe_node(ros_env):
    """Yield (a node, a publisher to its own subscription, the messages it took)."""
    rclpy.init()
    node = rclpy.create_node('probe')
    taken = []
    node.create_subscription(String, '/probe', lambda m: taken.append(m.data), 10)
    yield node, node.create_publisher(String, '/probe', 10), taken
    node.destroy_node()
    rclpy.try_shutdown()


def send_and_spin(publisher, executor, data, seconds=0.3):
    """Publish ``data`` (None: nothing), then spin ``executor`` for ``seconds``."""
    if data is not None:
        publisher.publish(String(data=data))
    executor.spin_until_future_complete(Future(), timeout_sec=seconds)


def test_a_node_moved_to_a_new_events_executor_takes_each_message_one_event_late(probe_node):
    """
    The cause of the bench's stalls (docs/performance.md, "A message taken one event late").

    rclpy 7.1's EventsExecutor and rmw_fastrtps: a message that comes while a node is
    between two executors gets no event in the second, and each later message's
    event takes the one before.  If this fails, the middleware changed: see the doc.
    """
    node, publisher, taken = probe_node
    first = EventsExecutor()
    first.add_node(node)
    send_and_spin(publisher, first, 'a')
    first.remove_node(node)
    publisher.publish(String(data='b'))      # between the two executors
    second = EventsExecutor()
    second.add_node(node)
    send_and_spin(publisher, second, None)
    assert taken == ['a']
    send_and_spin(publisher, second, 'c')
    send_and_spin(publisher, second, 'd')
    assert taken == ['a', 'b', 'c']


def test_the_bench_spins_a_node_on_one_executor_so_nothing_comes_late(probe_node):
    """A message between two of bench.spin_for's spins is taken at once in the second."""
    node, publisher, taken = probe_node
    executor = EventsExecutor()
    executor.add_node(node)
    bench.spin_for(executor, node, 0.3, until=lambda: taken)
    publisher.publish(String(data='a'))
    bench.spin_for(executor, node, 0.3, until=lambda: taken)
    publisher.publish(String(data='b'))      # between the two spins
    bench.spin_for(executor, node, 0.3, until=lambda: len(taken) > 1)
    assert taken == ['a', 'b']
    executor.shutdown()


def test_self_time_groups_samples_by_function():
    samples, top = self_time(FOLDED)
    assert samples == 7
    assert top == [('spin_node (node_main.py)', 3 / 7),
                   ('Publisher.publish (rclpy/publisher.py)', 2 / 7),
                   ('_find_and_load (<frozen importlib._bootstrap>)', 1 / 7),
                   (UNREADABLE, 1 / 7)]
    assert self_time(FOLDED, top=1)[1] == [('spin_node (node_main.py)', 3 / 7)]


def _can_profile():
    try:
        py_spy()
    except RuntimeError:
        return False
    scope = Path('/proc/sys/kernel/yama/ptrace_scope')
    return os.geteuid() == 0 or not scope.exists() or scope.read_text().strip() == '0'


@pytest.mark.skipif(not _can_profile(), reason='py-spy needs the right to ptrace the nodes')
def test_profile_samples_both_nodes(processes, tmp_path):
    code, out, folder = _run_bench(processes, tmp_path, '--profile', '--seconds', '2')
    assert code == 0, out
    figures = json.loads((folder / 'profile.json').read_text())
    for name in ('plant', 'controller'):
        assert figures[name]['samples'] > 40, name          # 2 s at 200 Hz, 40 % busy
        assert 0 < figures[name]['busy_share'] <= 1.2, name
        assert sum(share for _, share in figures[name]['top']) <= 1 + 1e-9
        assert (folder / f'{name}.folded').stat().st_size > 0
    functions = {frame for name in figures for frame, _ in figures[name]['top']}
    assert any('publish' in frame for frame in functions)
    assert (folder / 'profile.png').read_bytes()[:4] == b'\x89PNG'
    for name in ('plant', 'controller'):
        assert 'Traceback' not in (folder / f'{name}.log').read_text()


def test_profile_without_py_spy_says_how_to_get_it(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr('sys.executable', str(tmp_path / 'python'))
    monkeypatch.setenv('PATH', str(tmp_path))
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path / 'runs'))
    with pytest.raises(RuntimeError, match='requirements.txt'):
        py_spy()
    with pytest.raises(SystemExit) as exit_:
        bench.main(['--profile'])
    assert exit_.value.code == 2
    assert 'py-spy not found' in capsys.readouterr().err
    assert not (tmp_path / 'runs').exists()          # no empty run folder left behind
