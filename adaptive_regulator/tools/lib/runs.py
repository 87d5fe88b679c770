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

"""Run folders: every run writes into a new folder under runs/ and says where."""

import datetime
import os
import pathlib


def new_run_dir(kind, root=None):
    """
    Create and return a fresh folder runs/<date>-<time>-<kind>[-N].

    The root is ``root``, else $ADAPTIVE_REGULATOR_RUNS, else ./runs.
    """
    root = pathlib.Path(root or os.environ.get('ADAPTIVE_REGULATOR_RUNS', 'runs'))
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    for attempt in range(1000):
        path = root / (f'{stamp}-{kind}' + (f'-{attempt}' if attempt else ''))
        try:
            path.mkdir(parents=True)
        except FileExistsError:
            continue
        print(f'run folder: {path.resolve()}', flush=True)
        return path
    raise RuntimeError(f'cannot create a run folder under {root}')
