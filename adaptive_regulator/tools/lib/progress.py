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
Progress of the long commands (tune, verdict, montecarlo): a bar with an ETA, or lines.

On a terminal a tqdm bar on stderr; when stderr is not one (CI, a pipe, a log
file) the bar is off (tqdm's ``disable=None``) and ``Bar.say`` prints the
caller's plain line instead, one per step.
"""

import sys

from tqdm import tqdm


def compile_note(first: str) -> str:
    """Return the note that the ``first`` piece of work also compiles the numba engine."""
    return (f'note: the {first} also compiles the engine in each worker (up to a minute; numba '
            'caches it for the next runs)')


class Bar:
    """A progress bar over ``total`` steps of ``unit``, described by ``desc``."""

    def __init__(self, total: int, desc: str, unit: str):
        self.bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=None,
                        dynamic_ncols=True)

    def step(self, line: str, count: int = 1, status: str = '') -> None:
        """Advance by ``count``; ``status`` beside the bar, or ``line`` when it is off."""
        if self.bar.disable:
            print(line, file=sys.stderr, flush=True)
            return
        if status:
            self.bar.set_postfix_str(status, refresh=False)
        self.bar.update(count)

    def say(self, line: str) -> None:
        """Print ``line`` to stderr above the bar."""
        tqdm.write(line, file=sys.stderr)

    def close(self) -> None:
        """End the bar (its last state stays on the terminal)."""
        self.bar.close()

    def __enter__(self):
        """Return the bar, closed at the end of the block."""
        return self

    def __exit__(self, *_):
        """Close the bar."""
        self.close()
