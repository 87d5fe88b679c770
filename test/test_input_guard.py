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

"""Rules for when the controller may act, and how it comes back after bad inputs."""

from adaptive_regulator.nodes.input_guard import InputGuard
import numpy as np
import pytest

Q, QD, X = np.zeros(2), np.zeros(2), np.array([1.0, 0.5])
NAN = np.array([np.nan, 0.0])


@pytest.fixture
def guard():
    return InputGuard(pose_timeout=0.1, hold_off=0.05, max_dt=0.1)


def test_first_valid_inputs_start_at_once_and_a_repeated_stamp_does_not_adapt(guard):
    assert guard.check(0.0, Q, QD, X, 0.0) == (True, 0.0)
    assert guard.check(0.0, Q, QD, X, 0.0) == (True, 0.0)
    assert guard.check(0.001, Q, QD, X, 0.001) == (True, pytest.approx(0.001))


@pytest.mark.parametrize('inputs, words', [
    ((None, None, X, 0.0), 'does not map'),
    ((NAN, QD, X, 0.0), 'NaN'),
    ((Q, NAN, X, 0.0), 'NaN'),
    ((Q, QD, None, None), 'no valid pose'),
    ((Q, QD, X, -0.2), 'pose is 0.200 s old'),
])
def test_bad_inputs_give_the_safe_command_with_a_reason(guard, inputs, words):
    assert guard.check(0.0, *inputs) == (False, 0.0)
    assert words in guard.reason


def test_stamps_going_back_or_jumping_forward_are_refused(guard):
    assert guard.check(1.0, Q, QD, X, 1.0)[0]
    assert guard.check(0.5, Q, QD, X, 0.5) == (False, 0.0)
    assert 'went back' in guard.reason
    assert guard.check(0.9, Q, QD, X, 0.9) == (False, 0.0)
    assert 'jumped forward' in guard.reason


def test_control_resumes_after_hold_off_of_valid_inputs(guard):
    assert guard.check(0.0, Q, QD, X, 0.0)[0]
    assert not guard.check(0.001, NAN, QD, X, 0.001)[0]
    acted = [guard.check(round(0.001 * k, 3), Q, QD, X, round(0.001 * k, 3)) for k in range(2, 60)]
    first = next(k for k, (act, _) in enumerate(acted, start=2) if act)
    assert first == 52                       # valid from t = 0.002, plus 0.05 s
    assert acted[first - 2][1] == pytest.approx(0.001)   # one step of adaptation, no catch-up
    assert guard.reason == ''


def test_joint_states_that_stop_are_flagged_once_per_silence():
    guard = InputGuard(pose_timeout=0.1, hold_off=0.05, max_dt=0.1, state_timeout=0.25)
    assert not guard.stale(10.0)                  # nothing came yet: still waiting
    assert guard.check(0.0, Q, QD, X, 0.0) == (True, 0.0)
    assert not guard.stale(10.0)                  # state 0 alone: the plant's time has not run
    assert guard.check(0.0005, Q, QD, X, 0.0005) == (True, pytest.approx(0.0005))
    assert not guard.stale(0.2)
    message = guard.stale(0.3)
    assert 'no joint state for 0.300 s' in message and guard.reason == message
    assert not guard.stale(0.4)                   # once per silence
    # Contiguous stamps again (a lockstep plant that paused): the law goes on.
    assert guard.check(0.001, Q, QD, X, 0.001) == (True, pytest.approx(0.0005))
    assert guard.reason == '' and guard.stale(0.3)   # a new silence is flagged again
    # After a cut in real time the stamps jump: the safe command, then the hold-off.
    assert guard.check(2.0, Q, QD, X, 2.0) == (False, 0.0) and 'jumped' in guard.reason
    assert guard.stale(0.3) and 'jumped' in guard.reason   # a given reason stays
    assert guard.check(2.001, Q, QD, X, 2.001) == (False, 0.0)


def test_a_lockstep_start_is_no_loss_of_joint_states():
    # Copies of state 0 come WAIT_PERIOD (0.1 s) apart, or further while the plant awaits
    # its readers' acknowledgements: silences longer than state_timeout, yet no fault.
    guard = InputGuard(pose_timeout=0.1, hold_off=0.05, max_dt=0.1, state_timeout=0.1)
    for _ in range(5):
        assert guard.check(0.0, Q, QD, X, 0.0)[0]
        assert not guard.stale(0.35)
    assert guard.check(0.001, Q, QD, X, 0.001) == (True, pytest.approx(0.001))   # time runs
    assert 'no joint state for 0.120 s' in guard.stale(0.12)
