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
Scalar pieces shared by every compiled kernel: tanh, the clip of a box, the peak, the turn.

Each matches the NumPy of core/regulator.py to rounding, and lets a NaN through
(docs/performance.md, "Compiled Monte-Carlo engine").
"""

import numba
import numpy as np

# fastmath without 'nnan'/'ninf' (a NaN must stay visible) and without 'reassoc' (the sums
# keep regulator.step's order): FMA contraction, x / y as x * (1 / y), the sign of zero.
FASTMATH = {'contract', 'nsz', 'arcp'}
RESYNC = 256            # steps between libm sin/cos of q; in between, the angles are turned


@numba.njit(inline='always')
def turn(s, c, d):   # pragma: no cover (compiled)
    """
    Rotate the unit vector (c, s) by a small angle |d| < 0.1 rad; return its (sin, cos).

    sin d and cos d from their Taylor series to d^9 and d^10: the first term left out is
    below 1e-18.  Callers resync with libm every RESYNC steps, so rounding cannot build up.
    """
    d2 = d * d
    sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0))))
    cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (
        1.0 - d2 / 90.0))))
    return s * cd + c * sd, c * cd - s * sd


@numba.njit(inline='always')
def tanh(x):   # pragma: no cover (compiled)
    """Return the hyperbolic tangent as expm1(2x) / (expm1(2x) + 2): one libm call."""
    if abs(x) > 20.0:       # tanh(20) = 1 to double precision; expm1 would overflow later
        return 1.0 if x > 0 else -1.0
    u = np.expm1(2.0 * x)
    return u / (u + 2.0)


@numba.njit(inline='always')
def clip(value, lower, upper):   # pragma: no cover (compiled)
    """np.minimum(np.maximum(v, lower), upper): a NaN stays NaN, as in Box.clip."""
    if value < lower:
        value = lower
    if value > upper:
        value = upper
    return value


@numba.njit(inline='always')
def peak(current, value):   # pragma: no cover (compiled)
    """np.maximum(current, value): a NaN propagates."""
    if value > current or value != value:
        return value
    return current


@numba.njit(inline='always')
def cross(a0, a1, a2, b0, b1, b2):   # pragma: no cover (compiled)
    """Return a x b of two 3-vectors given by their components."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
