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
  by zero effort.
- 'realtime': step k is due at anchor + k dt, the anchor being the first tick;
  at most ``MAX_LAG_STEPS`` are caught up at once, then the anchor moves on.
- 'lockstep': state k waits for the command that answers it (the first
  command after it).  Simulated time starts with the first command once
  enough subscribers are matched; until then state 0 is re-published.  A state
  whose answer does not come within ``lockstep_timeout`` is stepped on the
  watchdog's effort (an answer arriving later then counts for the next state).
- Duration: after ``last_step`` steps nothing more is stepped.
"""

import numpy as np

MODES = ('realtime', 'lockstep')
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
        self.published_at = None            # when state k went out
        self.started = mode == 'realtime'
        self.anchor = None                  # realtime: the time of state 0
        self.lockstep_timeouts = 0          # lockstep: steps taken without an answer
        self.re_anchored = 0                # realtime: times it fell MAX_LAG_STEPS behind

    @property
    def finished(self):
        """Whether the duration has been reached."""
        return self.last_step is not None and self.k >= self.last_step

    def watchdog_effort(self, now):
        """Return the newest command, or zero once it is older than command_timeout."""
        if now - self.command_time > self.command_timeout:
            return np.zeros_like(self.command)
        return self.command

    def on_command(self, command, now, subscribers_ready):
        """Keep ``command``; return the efforts to step with now (lockstep: it answers k)."""
        self.command, self.command_time = command, now
        if self.mode != 'lockstep' or self.finished:
            return []
        if not self.started:
            if not subscribers_ready:
                return []
            self.started = True
        return [command]

    def on_tick(self, now):
        """Return (efforts to step with, whether to re-publish state 0) for a timer tick."""
        if self.finished:
            return [], False
        if self.mode == 'lockstep':
            if not self.started:
                return [], True
            if self.published_at is not None and now - self.published_at > \
                    self.lockstep_timeout:
                self.lockstep_timeouts += 1
                return [self.watchdog_effort(now)], False
            return [], False
        if self.anchor is None:
            self.anchor = now - self.dt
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

    def published(self, now):
        """Note that state k went out at ``now``."""
        self.published_at = now
