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

"""The plant's stepping rules without DDS: watchdog, lockstep, real-time catch-up, duration."""

import numpy as np
from sim_bridge.stepping import MAX_LAG_STEPS, Stepping

DT = 0.0625     # a power of two: the tick times below are exact in binary


def lockstep(**kwargs):
    return Stepping('lockstep', 2, DT, command_timeout=0.05, lockstep_timeout=1.0, **kwargs)


def realtime(**kwargs):
    return Stepping('realtime', 2, DT, command_timeout=0.05, lockstep_timeout=1.0, **kwargs)


def step_all(stepping, efforts):
    for _ in efforts:
        stepping.stepped()
    return efforts


def start(stepping, now):
    """Release a held real-time plant with an answer to state 0 at ``now``: k = 1."""
    stepping.published(now)
    assert len(step_all(stepping, stepping.on_command(np.zeros(2), now, True, answers=0))) == 1
    return stepping


def test_watchdog_zeroes_a_command_older_than_the_timeout():
    s = realtime()
    s.on_command(np.array([2.0, -1.0]), 10.0, True)
    np.testing.assert_array_equal(s.watchdog_effort(10.049), [2.0, -1.0])
    np.testing.assert_array_equal(s.watchdog_effort(10.0501), [0.0, 0.0])
    np.testing.assert_array_equal(realtime().watchdog_effort(0.0), [0.0, 0.0])   # none yet


def test_lockstep_republishes_state_0_until_subscribers_match_then_steps_per_command():
    s = lockstep()
    s.published(0.0)
    assert s.on_tick(0.1) == ([], True)
    assert s.on_command(np.ones(2), 0.15, subscribers_ready=False) == []
    assert not s.started and s.k == 0
    efforts = s.on_command(np.array([1.0, 2.0]), 0.2, subscribers_ready=True)
    assert s.started and [e.tolist() for e in step_all(s, efforts)] == [[1.0, 2.0]]
    s.published(0.2)
    assert s.on_tick(0.3) == ([], False)        # started: no re-publishing, answer not late
    assert len(step_all(s, s.on_command(np.zeros(2), 0.35, True))) == 1 and s.k == 2


def test_lockstep_steps_on_the_watchdog_when_the_answer_is_late():
    s = lockstep()
    step_all(s, s.on_command(np.array([3.0, 3.0]), 0.0, True))
    s.published(0.0)
    assert s.on_tick(0.9) == ([], False)
    efforts, republish = s.on_tick(1.01)
    assert not republish and s.lockstep_timeouts == 1
    np.testing.assert_array_equal(efforts, [[0.0, 0.0]])   # the last command is 1 s old


def test_realtime_runs_the_steps_due_and_re_anchors_when_far_behind():
    s = realtime()
    assert s.on_tick(5.0) == ([], True)             # held at state 0
    start(s, 5.0)                                   # the first answer: step 1 at once
    assert len(step_all(s, s.on_tick(5.0 + 3.5 * DT)[0])) == 3        # k = 4 due by now
    behind = s.on_tick(5.0 + 100 * DT)[0]          # 96 steps late: catch up one, re-anchor
    assert len(step_all(s, behind)) == 1 and s.re_anchored == 1
    assert len(s.on_tick(5.0 + 100.5 * DT)[0]) == 0
    assert len(s.on_tick(5.0 + (100 + MAX_LAG_STEPS) * DT)[0]) == MAX_LAG_STEPS   # the most


def test_nothing_is_stepped_after_the_duration():
    s = lockstep(last_step=3)
    s.published(0.0)
    for _ in range(3):
        assert len(step_all(s, s.on_command(np.ones(2), 0.0, True))) == 1
    assert s.finished and s.on_command(np.ones(2), 0.0, True) == []
    assert s.on_tick(5.0) == ([], False)
    s = start(realtime(last_step=3), 1.0)
    assert len(step_all(s, s.on_tick(1.0 + 8 * DT)[0])) == 2      # 8 due, 2 left
    assert s.finished and s.on_tick(2.0) == ([], False)


def test_late_answers_to_a_republished_state_0_are_dropped_and_cannot_slip_the_pairing():
    """The slip once seen in demo runs: answers to copies of state 0 arriving after the start."""
    s = lockstep()
    s.published(0.0)
    assert s.on_command(np.full(2, 0.1), 0.1, False, answers=0) == []     # not ready yet
    assert len(step_all(s, s.on_command(np.full(2, 0.2), 0.2, True, answers=0))) == 1
    for late in (0.3, 0.4):                 # two more answers to earlier copies of state 0
        assert s.on_command(np.full(2, late), late, True, answers=0) == []
    assert s.k == 1 and s.dropped == 2
    np.testing.assert_array_equal(s.command, [0.2, 0.2])
    efforts = s.on_command(np.full(2, 1.0), 0.5, True, answers=s.stamp_ns(1))
    assert [e.tolist() for e in step_all(s, efforts)] == [[1.0, 1.0]] and s.k == 2


def test_bare_commands_fall_back_to_arrival_order():
    """Without a stamp the same late answer is taken for the next state (the fallback)."""
    s = lockstep()
    s.published(0.0)
    step_all(s, s.on_command(np.full(2, 0.2), 0.2, True))
    step_all(s, s.on_command(np.full(2, 0.3), 0.3, True))     # in truth an answer to state 0
    assert s.k == 2 and s.bare == 2 and s.dropped == 0


def test_a_command_answering_an_old_state_is_never_applied_in_real_time():
    """A command held up in the network is older, in simulated time, than its arrival says."""
    s = start(realtime(), 1.0)
    step_all(s, s.on_tick(1.0 + 9 * DT)[0])                  # k = 10, 0.625 s simulated
    s.on_command(np.array([4.0, 4.0]), 1.0 + 9 * DT, True, answers=s.stamp_ns(10))
    np.testing.assert_array_equal(s.watchdog_effort(1.0 + 9 * DT), [4.0, 4.0])
    s.on_command(np.array([5.0, 5.0]), 1.0 + 9 * DT, True, answers=s.stamp_ns(8))  # 2 steps old
    np.testing.assert_array_equal(s.watchdog_effort(1.0 + 9 * DT), [0.0, 0.0])


def test_an_answer_to_a_state_whose_publish_blocked_is_never_applied_after_the_block():
    """The answer is younger than its state's send began: a 2 s block makes it 2 s old."""
    s = start(realtime(), 1.0)
    s.published(3.0, began=1.0)         # the publish of state 1 blocked from 1.0 s to 3.0 s
    s.on_command(np.array([4.0, 4.0]), 3.001, True, answers=s.stamp_ns())
    np.testing.assert_array_equal(s.watchdog_effort(3.001), [0.0, 0.0])
    step_all(s, s.on_tick(3.0 + DT)[0])
    s.published(3.0 + DT + 1e-4, began=3.0 + DT)      # state 2 went out at once
    s.on_command(np.array([5.0, 5.0]), 3.0 + DT + 0.01, True, answers=s.stamp_ns())
    np.testing.assert_array_equal(s.watchdog_effort(3.0 + DT + 0.01), [5.0, 5.0])


def test_a_republished_state_keeps_its_first_time_and_old_states_are_forgotten():
    s = lockstep()
    s.published(0.0)
    s.published(0.5)                    # state 0 again
    assert s.sent_at == {0: 0.0}
    for k in range(1, 10):
        s.stepped()
        s.published(float(k))
    assert sorted(s.sent_at) == [s.stamp_ns(k) for k in range(10 - s.keep, 10)]


def test_missed_periods_count_states_not_answered_before_the_next_one():
    s = realtime()
    start(s, 1.0)                                                        # k = 1
    s.on_command(np.ones(2), 1.0, True, answers=s.stamp_ns(1))           # on time
    step_all(s, s.on_tick(1.0 + 2 * DT)[0])                              # k = 3
    s.on_command(np.ones(2), 1.0 + 2 * DT, True, answers=s.stamp_ns(2))  # state 2: late
    assert (s.on_time, s.late, s.missed()) == (2, 1, 1)   # state 2 not answered in time
    assert s.lag_max == 1
    step_all(s, s.on_tick(1.0 + 20 * DT)[0])                # 2 steps old: zero effort
    assert s.zero_steps >= 1


def test_realtime_holds_state_0_until_the_first_answer_then_steps_from_its_arrival():
    """As a robot's brakes hold it: a controller 2 s late finds the arm at q0, at k = 0."""
    s = realtime()
    for tick in np.arange(1, 33) * DT:            # 2 s of ticks: re-publish, never step
        assert s.on_tick(tick) == ([], True)
        s.published(tick)
    assert s.k == 0 and s.zero_steps == 0 and not s.started
    assert s.sent_at == {0: 2.0}                  # the newest copy's time
    assert s.on_command(np.ones(2), 2.01, False, answers=0) == []    # no readers yet
    assert s.on_command(np.ones(2), 2.01, True, answers=s.stamp_ns(7)) == []  # never sent
    assert not s.started and s.on_time == 0
    efforts = s.on_command(np.full(2, 3.0), 2.02, True, answers=0)
    np.testing.assert_array_equal(s.watchdog_effort(2.03), [3.0, 3.0])   # not aged by the hold
    assert [e.tolist() for e in step_all(s, efforts)] == [[3.0, 3.0]] and s.on_time == 1
    assert s.on_command(np.full(2, 9.0), 2.03, True, answers=0) == []  # a copy's: dropped
    assert s.dropped == 2 and s.command.tolist() == [3.0, 3.0]
    assert s.on_tick(2.02 + 0.5 * DT) == ([], False)        # step 2 is due at 2.02 + DT
    assert len(s.on_tick(2.02 + 1.01 * DT)[0]) == 1
