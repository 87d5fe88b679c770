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
A command stopped by SIGINT, SIGTERM or SIGHUP cleans up as after a failure.

Python's default ends a process on SIGTERM and SIGHUP without running any
``finally:``, so the processes a command started (the loop's nodes, the
workers) would run on.  Here each of the three raises SystemExit(128 + signal)
in the main thread: every cleanup on the way out runs, and the exit status is
the shell's for that signal, without a traceback (docs/safety.md).
"""

import functools
import signal
import sys
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def stops_cleanly(main):
    """
    Decorate a command's ``main``: while it runs, SIGINT, SIGTERM and SIGHUP raise SystemExit.

    Only in the main thread (a signal handler can be set nowhere else); the
    handlers before are put back when ``main`` returns, so a test may call it.
    """
    prog = main.__module__.rpartition('.')[2]

    def stop(signum, _frame):
        # Once: a second signal must not cut the cleanup short (it is bounded in time).
        for sig in SIGNALS:
            signal.signal(sig, signal.SIG_IGN)
        print(f'{prog}: {signal.Signals(signum).name}: stopping what it started',
              file=sys.stderr, flush=True)
        raise SystemExit(128 + signum)

    @functools.wraps(main)
    def wrapped(*args, **kwargs):
        if threading.current_thread() is not threading.main_thread():
            return main(*args, **kwargs)
        before = {sig: signal.signal(sig, stop) for sig in SIGNALS}
        try:
            return main(*args, **kwargs)
        finally:
            for sig, handler in before.items():
                signal.signal(sig, handler)
    return wrapped
