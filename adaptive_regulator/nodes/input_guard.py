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
When the controller may act: validity of its inputs, and the way back after bad ones.

Pure Python (no rclpy), so that every rule is testable without DDS.  The safe
command is zero effort (what ros2_control writes on deactivate); while the
inputs are invalid the adaptation is frozen.  Control resumes once the inputs
have been valid for ``hold_off`` seconds of joint-state time; the very first
valid inputs start it at once.
"""

import numpy as np


class InputGuard:
    """Judge each joint state with the newest pose; return whether and how far to adapt."""

    def __init__(self, pose_timeout, hold_off, max_dt, state_timeout=np.inf):
        self.pose_timeout, self.hold_off, self.max_dt = pose_timeout, hold_off, max_dt
        self.state_timeout = state_timeout
        self.silent = False         # no joint state for longer than state_timeout
        self.running = False        # whether the joint-state stamps have moved yet
        self.last_t = None          # stamp of the last joint state judged
        self.valid_since = None     # since when valid after a fault (-inf: no hold-off due)
        self.started = False        # whether the law has ever run
        self.reason = 'waiting for joint states and a pose'

    def check(self, t, q, qdot, x, x_stamp):
        """
        Return (act, dt) for a joint state at stamp t (reason in self.reason if not act).

        q, qdot are the configured joints (None if the message did not map);
        x, x_stamp the newest valid pose (None before the first).  dt is the
        time to adapt over: 0 for a repeated stamp.
        """
        last, self.last_t, self.silent = self.last_t, t, False
        self.running = self.running or (last is not None and t != last)
        reason = self._fault(t, last, q, qdot, x, x_stamp)
        if reason:
            self.reason, self.valid_since = reason, None
            return False, 0.0
        if self.valid_since is None:
            self.valid_since = t
        # 1 ns of slack: stamps are sums of float seconds.
        if self.started and t - self.valid_since < self.hold_off - 1e-9:
            self.reason = f'holding off: inputs valid for {t - self.valid_since:.3f} s'
            return False, 0.0
        dt = 0.0 if last is None or not self.started else t - last
        self.started, self.reason, self.valid_since = True, '', -np.inf
        return True, dt

    def stale(self, age):
        """
        Report the inputs lost once no joint state has come for ``age`` > state_timeout.

        Only once the stamps have moved: a lockstep plant sends copies of state 0,
        WAIT_PERIOD apart or held back for its readers' acknowledgements, until its
        time starts (sim_bridge/sim_node.py); that wait is no loss.
        ``age`` is wall-clock time: joint-state time stops with the joint states.
        Return the message once per silence ('' otherwise); it becomes the reason
        unless one is already given.  The next joint state is judged by the usual
        rules: after a cut in real time its stamp jumps (max_dt, then the
        hold-off); a lockstep plant that only paused goes on where it stopped.
        """
        if self.silent or not self.running or age <= self.state_timeout:
            return ''
        self.silent = True
        message = f'no joint state for {age:.3f} s (> joint_state_timeout)'
        self.reason = self.reason or message
        return message

    def _fault(self, t, last, q, qdot, x, x_stamp):
        """Return why these inputs cannot drive the law, or ''."""
        if q is None:
            return 'joint state does not map onto the configured joints'
        if not (np.isfinite(q).all() and np.isfinite(qdot).all()):
            return 'joint state has NaN or Inf values'
        if last is not None and t < last:
            return f'joint-state stamp went back by {last - t:.6f} s (plant restarted?)'
        if last is not None and t - last > self.max_dt:
            return f'joint-state stamp jumped forward by {t - last:.3f} s (> max_dt)'
        if x is None:
            return 'no valid pose yet'
        if t - x_stamp > self.pose_timeout:
            return f'pose is {t - x_stamp:.3f} s old (> pose_timeout)'
        return ''
