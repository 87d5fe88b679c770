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
The convergence rule: what "settled" means in every figure of the batch commands.

A plant has converged when its trace is finite and |e| < TOLERANCE from its settle
time on, for at least the last HOLD seconds of the run (docs/comparison.md).
"""

import numpy as np

TOLERANCE = 1e-3        # [m]: 1 mm
HOLD = 1.0              # [s]


def steps_of(duration, dt):
    """Return the samples of a run of duration [s] at dt: t = 0 .. duration."""
    return int(round(duration / dt)) + 1


def settle_times(result, dt, steps):
    """
    Return each plant's settle time [s]: the sample after its last |e| >= TOLERANCE.

    NaN where the error never fell below the tolerance within the run or the trace was
    not finite.
    """
    last = np.asarray(result.last_above)
    settle = np.where(last + 1 >= steps, np.nan, (last + 1) * dt)
    return np.where(result.finite, settle, np.nan)


def converged(settle, finite, duration):
    """Return the per-plant mask: finite and settled at least HOLD before the end."""
    with np.errstate(invalid='ignore'):
        return (np.asarray(settle) <= duration - HOLD) & np.asarray(finite, dtype=bool)


def settle_time(t, err_norm, tol=TOLERANCE):
    """
    Return the first time of ``t`` after which ``err_norm`` stays below ``tol``, or None.

    The rule of one recorded trace (a NaN counts as above); settle_times is the same
    rule for a batch, from each plant's last sample above.
    """
    above = np.flatnonzero(~(np.asarray(err_norm) < tol))
    if above.size == 0:
        return float(t[0])
    if above[-1] + 1 >= len(t):
        return None
    return float(t[above[-1] + 1])
