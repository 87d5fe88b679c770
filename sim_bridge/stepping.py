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
When the plant steps, and with which effort: the plant node's rules, without ROS.

The node reports what happens (a command arrived, a timer fired, a step was
taken) with the monotonic time, and does what the rules return: the efforts
to step with, in order, and whether to re-publish state 0.

- Watchdog (both modes): a command older than ``command_timeout`` is replaced
  by zero effort.  Its age is the wall time since it arrived and, for a command
  that names the state it answers, also the simulated time since that state
  and the wall time since that state began to go out (the command cannot be
  older): a command held up in the network (a cut link, retransmitted later)
  or in the plant's own queue (a publish that blocked) is never applied late.
- 'realtime': the arm is held at state 0, as a robot's brakes hold it until its
  control loop runs: state 0 is re-published every tick and nothing is stepped
  until the first command (once the node reports its readers ready).  That
  command answers state 0 and is applied at once; step k is then due at
  anchor + k dt, the anchor being one period before that command.  At most
  ``MAX_LAG_STEPS`` are caught up at once, then the anchor moves on.  So a
  real-time run starts where the lockstep run starts, whenever the controller
  first answers (docs/nodes.md, "Modes").
- 'lockstep': state k waits for the command that answers it: the command that
  names state k's stamp, or for a bare command (no stamp) the first command
  after it. A stamped command that answers another state (a late answer to a
  re-published state 0, or to a state already stepped on the watchdog) is
  dropped: the pairing cannot slip (in real time too, for the copies of state 0
  and for a state never sent before the start). Simulated time starts with the
  first command once the node reports its readers ready (enough subscribers
  matched, and state 0 acknowledged by the reliable ones); until then state 0 is
  re-published. A state whose answer does not come within ``lockstep_timeout``
  is stepped on the watchdog's effort.
- Duration: after ``last_step`` steps nothing more is stepped.
"""

import numpy as np

MAX_LAG_STEPS = 10     # realtime: catch up at most this many steps, then re-anchor


class Stepping:
    """The state of the rules: step count k, the newest command, the clocks."""

    def __init__(self, mode, n, dt, command_timeout, lockstep_timeout, last_step=None):
        self.mode, self.dt = mode, dt
        self.command_timeout, self.lockstep_timeout = command_timeout, lockstep_timeout
        self.last_step = last_step          # None: run until shut down
        self.k = 0
        self.command = np.zeros(n)
        self.command_time = -np.inf         # when the newest valid command arrived
        self.command_answers = None         # the stamp [ns] it answers, None if it names none
        self.dropped = 0                    # stamped commands that answered another state
        self.bare = 0                       # commands that named no state
        self.on_time = 0                    # commands answering the current state
        self.late = 0                       # realtime: answers to a state already superseded
        self.lag_max = 0                    # realtime: the most steps an answer came late
        self.zero_steps = 0                 # steps taken on the watchdog's zero effort
        self.published_at = None            # when state k went out
        self.sent_at = {}                   # stamp [ns] -> when that state began to go out
        self.keep = int(np.ceil(command_timeout / dt)) + 2     # states kept in sent_at
        self.started = False                # lockstep: time runs; realtime: the arm is free
        self.anchor = None                  # realtime: one period before step 1 was due
        self.lockstep_timeouts = 0          # lockstep: steps taken without an answer
        self.re_anchored = 0                # realtime: times it fell MAX_LAG_STEPS behind

    @property
    def finished(self):
        """Whether the duration has been reached."""
        return self.last_step is not None and self.k >= self.last_step

    def stamp_ns(self, k=None):
        """Return the stamp [ns] of state ``k`` (default: the current one)."""
        return round((self.k if k is None else k) * self.dt * 1e9)

    def _age(self, now):
        """Return how old the newest command is [s]: since it arrived, or since its state."""
        age = now - self.command_time
        if self.command_answers is not None:
            age = max(age, (self.stamp_ns() - self.command_answers) * 1e-9)
            sent = self.sent_at.get(self.command_answers)
            if sent is not None:
                age = max(age, now - sent)
        return age

    def watchdog_effort(self, now):
        """Return the newest command, or zero once it is older than command_timeout."""
        if self._age(now) > self.command_timeout:
            if self.started:
                self.zero_steps += 1
            return np.zeros_like(self.command)
        return self.command

    def missed(self):
        """
        Return the states answered after the next state went out, or never (so far).

        Counted for commands that name their state; the real-time figure a
        ros2_control loop reports as overruns.
        """
        return max(0, self.k - self.on_time)

    def on_command(self, command, now, subscribers_ready, answers=None):
        """
        Take a command; return the efforts to step with now (lockstep: it answers k).

        ``answers`` is the stamp [ns] of the state the command names, None if none.
        """
        if answers is None:
            self.bare += 1
        elif answers != self.stamp_ns() and (self.mode == 'lockstep' or not self.started
                                             or answers == 0):
            self.dropped += 1
            return []
        elif answers == self.stamp_ns():
            # Answers to the copies of state 0 sent before the start count as one.
            self.on_time += int(self.started or subscribers_ready)
        else:
            self.late += 1
            self.lag_max = max(self.lag_max, round((self.stamp_ns() - answers) * 1e-9 / self.dt))
        self.command, self.command_time, self.command_answers = command, now, answers
        if self.finished or (self.mode == 'realtime' and self.started):
            return []
        if not self.started:
            if not subscribers_ready:
                return []
            self.started = True
            self.anchor = now - self.dt     # step 1 is due now
        return [command]

    def on_tick(self, now):
        """Return (efforts to step with, whether to re-publish state 0) for a timer tick."""
        if self.finished:
            return [], False
        if not self.started:
            return [], True
        if self.mode == 'lockstep':
            if self.published_at is not None and now - self.published_at > \
                    self.lockstep_timeout:
                self.lockstep_timeouts += 1
                return [self.watchdog_effort(now)], False
            return [], False
        behind = int((now - self.anchor) / self.dt) - self.k
        if behind > MAX_LAG_STEPS:
            self.re_anchored += 1
            self.anchor += (behind - 1) * self.dt
            behind = 1
        steps = max(0, behind)
        if self.last_step is not None:
            steps = min(steps, self.last_step - self.k)
        return [self.watchdog_effort(now)] * steps, False

    def stepped(self):
        """Note that one step was taken."""
        self.k += 1

    def published(self, now, began=None):
        """
        Note that state k went out at ``now``, its publishing having begun at ``began``.

        A state re-published (state 0 before the start) keeps its first time in
        lockstep; in real time the newest copy's, so that the first answer, applied
        at once, is not aged by the hold.  States older than command_timeout in
        simulated time are forgotten: their answers are too old by that rule already.
        """
        self.published_at = now
        began = now if began is None else began
        if self.mode == 'realtime' and not self.started:
            self.sent_at[self.stamp_ns()] = began
        else:
            self.sent_at.setdefault(self.stamp_ns(), began)
        self.sent_at.pop(self.stamp_ns(self.k - self.keep), None)
