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
The project's one error type and the validators that raise it.

Every check of a user's value names the parameter it belongs to, where that
name is known, so that the message reads ``name: reason`` and callers can
act on ``err.parameter`` without parsing the text.
"""

import numpy as np


class ConfigError(ValueError):
    """A parameter is invalid: ``parameter`` names it, ``reason`` says why."""

    def __init__(self, parameter, reason):
        super().__init__(f'{parameter}: {reason}')
        self.parameter = parameter
        self.reason = reason


def vector(name, value, size=None, *, minimum=None, positive=False):
    """
    Return ``value`` as a 1-D array of finite floats; raise ConfigError naming ``name``.

    ``size`` fixes the length; ``minimum`` gives a lower bound (>=), ``positive``
    requires every value > 0.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(name, f'expected a list of numbers, got {value!r}') from None
    if arr.ndim != 1:
        raise ConfigError(name, f'expected a list of numbers, got {value!r}')
    if size is not None and arr.size != size:
        raise ConfigError(name, f'expected {size} values, got {arr.size}')
    if not np.all(np.isfinite(arr)):
        raise ConfigError(name, f'values must be finite, got {arr.tolist()}')
    if positive and not np.all(arr > 0):
        raise ConfigError(name, f'values must be > 0, got {arr.tolist()}')
    if minimum is not None and not np.all(arr >= minimum):
        raise ConfigError(name, f'values must be >= {minimum}, got {arr.tolist()}')
    return arr
