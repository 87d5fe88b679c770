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

"""Keep the learned estimates across controller restarts: atomic save, checked load."""

import json
import os
import tempfile

import numpy as np

from ..core.errors import ConfigError
from ..core.regulator import check_estimates, Estimates


def save(path, estimates):
    """Write phi_hat and phi_j_hat to ``path`` atomically (temporary file, fsync, rename)."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix='.estimates-', dir=folder)
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as stream:
            json.dump({'phi_hat': estimates.phi_hat.tolist(),
                       'phi_j_hat': estimates.phi_j_hat.tolist()}, stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def load(path, config):
    """
    Return the Estimates saved in ``path``, or None if there is no such file.

    A file that cannot be read, or whose estimates do not fit the configured
    boxes, raises ConfigError: the controller must not start on bad state,
    nor silently discard what it had learned.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            data = json.load(stream)
        est = Estimates(np.array(data['phi_hat'], dtype=float),
                        np.array(data['phi_j_hat'], dtype=float))
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ConfigError('estimates_file', f'cannot read {path}: {err}') from err
    check_estimates(config, est, 'estimates_file', f'{path}:')
    return est
