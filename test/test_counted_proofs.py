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

"""
The loop's faults, counted over many runs (make stress; docs/testing.md, "Counted proofs").

Each test repeats one run N times and asserts the fault in none: a lockstep
stage or demo that waits out `lockstep_timeout`, a real-time peer that answers
every state one period late, a controller kill that blocks the plant's publish
or keeps the restarted controller from controlling.  The counts default to the
ones docs/nodes.md quotes; set them through the environment (LOCKSTEP_STAGES,
REALTIME_RUNS, DEMO_RUNS, REALTIME_DEMO_RUNS, ARM_DEMO_RUNS, KILLS).  Every run prints
one line (pytest -s).
"""

import json
import os

from adaptive_regulator.tools.dev import bench, kill_ab
from adaptive_regulator.tools.lib.bag_trace import load_trace
from adaptive_regulator.tools.lib.dds_run import mode_args, plant_diagnostics, run_demo
from adaptive_regulator.tools.lib.run_figures import headline, summarize
from adaptive_regulator.tools.lib.scenario import load_scenario
import numpy as np
import pytest
import rclpy

PAPER = 'config/paper_two_link.yaml'
LOCKSTEP_STAGES = int(os.environ.get('LOCKSTEP_STAGES', '50'))
REALTIME_RUNS = int(os.environ.get('REALTIME_RUNS', '20'))
DEMO_RUNS = int(os.environ.get('DEMO_RUNS', '30'))
REALTIME_DEMO_RUNS = int(os.environ.get('REALTIME_DEMO_RUNS', '10'))
ARM_DEMO_RUNS = int(os.environ.get('ARM_DEMO_RUNS', '10'))
KILLS = int(os.environ.get('KILLS', '100'))
SECONDS = 2.0           # [s] per bench stage, as `bench --seconds 2`
# The real-time rates at which the 2-core test machine keeps up with the bare echo; at
# 1 kHz it misses most periods with either peer, which hides a peer one period late.
RATES = (500, 250)
LATE_SHARE = 0.5     # of a real-time demo's answers; a peer one period late has 1.0
BLOCKED_MS = kill_ab.BLOCKED_MS     # the goals after a kill
CONTROL_AGAIN_S = 2.0

pytestmark = pytest.mark.stress


@pytest.fixture
def plant_context(ros_env):
    """Init rclpy in this process for the bench's in-process plant; yield the peers' env."""
    rclpy.init()
    yield ros_env
    rclpy.try_shutdown()


def demo_summary(ros_env, run, mode, rate=None, config=PAPER, duration=40.0):
    """Run `demo --mode MODE [--rate RATE]`'s loop (run_demo); return (bag, summary)."""
    setup = load_scenario(config)
    bag = run_demo([config], duration, run, int(ros_env['ROS_DOMAIN_ID']), timeout=900,
                   plant_args=mode_args(mode, rate))
    return bag, summarize(load_trace(bag, setup.config, setup.plant), setup.config)


# The issue's goals for the shipped 7-joint arms on the clock (docs/performance.md, "On the
# clock, per arm"): each settles as in lockstep with no zero-effort step, but under the
# demo's recorder on 2 cores answers still come 2-10 steps late, and the Panda at 500 Hz
# settles in 1.11-1.17x its lockstep time.  Strict: the day they hold, this must go.
@pytest.mark.xfail(strict=True, reason='answers 2-10 steps late under the recorder on 2 cores')
@pytest.mark.parametrize('config, rate, slack', [
    ('config/kuka_iiwa.yaml', 500.0, 1.1), ('config/kuka_iiwa.yaml', 1000.0, 1.25),
    ('config/franka_panda.yaml', 500.0, 1.1), ('config/franka_panda.yaml', 1000.0, 1.25)])
def test_real_time_demos_of_the_7_joint_arms_keep_up(ros_env, tmp_path, config, rate, slack):
    """
    `demo --mode realtime --rate R --duration 10` of a shipped 7-joint arm, ARM_DEMO_RUNS times.

    Each run settles within ``slack`` times the lockstep demo's settle time at the same
    rate, with no zero-effort step and no answer more than one step late.
    """
    _, lockstep = demo_summary(ros_env, tmp_path / 'lockstep', 'lockstep', rate, config, 10.0)
    goal = slack * lockstep['settle_time_1mm']
    print(f'{config} at {rate:.0f} Hz, lockstep: {headline(lockstep)}', flush=True)
    failed = []
    for i in range(ARM_DEMO_RUNS):
        bag, summary = demo_summary(ros_env, tmp_path / str(i), 'realtime', rate, config, 10.0)
        diag = plant_diagnostics(bag)
        settle = summary['settle_time_1mm']
        print(f'real-time {i + 1}/{ARM_DEMO_RUNS}: settle '
              f'{"none" if settle is None else f"{settle:.3f} s"} (goal {goal:.3f} s), '
              f'{diag["zero_effort_steps"]:.0f} zero-effort steps, answer lag max '
              f'{summary["answer_lag_steps_max"]}, {diag["missed_periods"]:.0f} missed periods, '
              f'{summary["skipped_states"]} skipped states; {headline(summary)}', flush=True)
        if settle is None or settle > goal or diag['zero_effort_steps'] \
                or summary['answer_lag_steps_max'] > 1:
            failed.append(i)
    assert not failed


def test_lockstep_bench_stages_against_the_controller_never_time_out(plant_context):
    stages = []
    for i in range(LOCKSTEP_STAGES):
        stages.append(bench.lockstep(bench.CONTROLLER, SECONDS, plant_context))
        print(f'lockstep stage {i + 1}/{LOCKSTEP_STAGES}: {stages[-1]["timeouts"]} timeouts, '
              f'RTF {stages[-1]["rtf"]:.2f}', flush=True)
    rtf = [s['rtf'] for s in stages]
    print(f'{sum(s["timeouts"] == 0 for s in stages)} of {len(stages)} stages without a '
          f'timeout; RTF {min(rtf):.2f}-{max(rtf):.2f}, median {np.median(rtf):.2f}')
    assert [s['timeouts'] for s in stages] == [0] * LOCKSTEP_STAGES


def test_real_time_bench_stages_have_no_peer_one_period_late(plant_context):
    """A peer one period late answers every state after the next went out: p50 >= 1 period."""
    late = []
    for i in range(REALTIME_RUNS):
        for rate in RATES:
            for name, peer in (('echo', bench.ECHO), ('loop', bench.CONTROLLER)):
                figures = bench.latency_figures(*bench.round_trips(peer, SECONDS,
                                                                   plant_context, rate))
                p50, missed = figures['rtt_p50_us'], figures['missed_share']
                print(f'run {i + 1}/{REALTIME_RUNS} {rate} Hz {name}: p50 {p50:.0f} us, '
                      f'{missed:.1%} missed', flush=True)
                if p50 >= 1e6 / rate:
                    late.append((i, rate, name, p50, missed))
    print(f'{len(late)} of {REALTIME_RUNS * len(RATES) * 2} stages one period late: {late}')
    assert not late


def test_real_time_demos_answer_most_states_within_their_period(ros_env, tmp_path):
    """
    The shipped nodes in `demo --mode realtime --rate 250`, REALTIME_DEMO_RUNS times.

    At 250 Hz this host keeps up (the bench's loop missed a median 0.6 % of its
    periods); a peer one period late would answer every state a step late.
    """
    late = []
    for i in range(REALTIME_DEMO_RUNS):
        bag, summary = demo_summary(ros_env, tmp_path / str(i), 'realtime', 250.0)
        share = summary['answer_lag_steps_nonzero'] / max(1, summary['answer_lags_checked'])
        print(f'real-time demo {i + 1}/{REALTIME_DEMO_RUNS}: {share:.1%} of '
              f'{summary["answer_lags_checked"]} answers a step or more late, '
              f'{plant_diagnostics(bag)["missed_periods"]:.0f} missed periods; '
              f'{headline(summary)}', flush=True)
        if share > LATE_SHARE:
            late.append((i, share))
    assert not late


def test_controller_kills_neither_block_the_plant_nor_keep_control_away(capsys):
    """The issue's goals over the default transport; on the 2-core VM the restarts miss 2 s."""
    blocks = max(1, KILLS // 25)
    code = kill_ab.main(['--transports', 'udp', '--blocks', str(blocks), '--kills', '25'])
    out = capsys.readouterr().out
    with capsys.disabled():
        print(out)
    rows = [json.loads(line) for line in
            open(out.split('per kill: ')[1].split()[0], encoding='utf-8')]
    assert code == 0 and len(rows) == blocks * 25
    publish = np.array([r['longest_publish_ms'] for r in rows])
    again = np.array([r['control_again_s'] for r in rows])
    assert publish.max() <= BLOCKED_MS and again.max() <= CONTROL_AGAIN_S, (
        f'{int((publish > BLOCKED_MS).sum())} publishes over {BLOCKED_MS} ms (max '
        f'{publish.max():.0f}), {int((again > CONTROL_AGAIN_S).sum())} restarts over '
        f'{CONTROL_AGAIN_S} s (max {again.max():.2f})')


def test_demos_never_wait_out_the_lockstep_timeout(ros_env, tmp_path):
    """`make demo`'s run (run_demo, 40 s of the paper scenario), DEMO_RUNS times."""
    failed = []
    for i in range(DEMO_RUNS):
        bag, summary = demo_summary(ros_env, tmp_path / str(i), 'lockstep')
        timeouts = plant_diagnostics(bag)['lockstep_timeouts']
        print(f'demo {i + 1}/{DEMO_RUNS}: {timeouts:.0f} lockstep timeouts, '
              f'{summary["answer_lag_steps_nonzero"]} of {summary["answer_lags_checked"]} '
              f'answers late; {headline(summary)}', flush=True)
        if timeouts or summary['answer_lag_steps_nonzero']:
            failed.append((i, timeouts, summary['answer_lag_steps_nonzero']))
    assert not failed
