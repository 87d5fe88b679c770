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
Where the plants of `montecarlo` and `tune` run: local worker processes, or a Dask cluster.

Both hand out a concurrent.futures.Executor, so simulate.py maps the same
picklable pieces over either (docs/tuning.md, "Scale-out").
"""

import concurrent.futures
import contextlib
import ctypes
import multiprocessing
import os
import signal

import numpy as np

from ..core.errors import ConfigError

CONNECT_TIMEOUT = 10.0     # [s] to reach a Dask scheduler
PR_SET_PDEATHSIG = 1       # prctl(2)
STOP_GRACE = 2.0           # [s] for a worker to end on SIGTERM before SIGKILL


@contextlib.contextmanager
def pool(scheduler=None, workers=None):
    """
    Yield a concurrent.futures.Executor for the chunk functions.

    ``workers`` local processes (default: one per core), or the Dask cluster whose
    scheduler listens at ``scheduler`` ('tcp://HOST:PORT').  A block left by an
    exception (a signal, tools/lib/signals.py) ends the local workers at once,
    without waiting for their pieces.
    """
    if scheduler is None:
        count = workers or os.cpu_count() or 1
        # spawn, not fork: a fork of a process whose numba threads (GNU OpenMP) have run
        # is terminated by libgomp.
        ex = concurrent.futures.ProcessPoolExecutor(
            count, mp_context=multiprocessing.get_context('spawn'), initializer=_worker_start)
        try:
            yield ex
        except BaseException:
            _end(ex)
            raise
        ex.shutdown()
        return
    try:
        from distributed import Client
        client = Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as err:
        raise ConfigError('--scheduler', f'cannot reach the Dask scheduler at {scheduler} '
                          f'({err}); start one with `dask scheduler` and workers with '
                          '`dask worker ADDRESS --nthreads 1` (docs/tuning.md)') from None
    with client:
        yield client.get_executor()


def _worker_start():
    """
    In each worker: end with the parent, even a killed one; leave SIGINT to the parent.

    A terminal's Ctrl-C reaches the whole process group; the parent ends the workers.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != multiprocessing.parent_process().pid:     # it died before the prctl
        os._exit(1)


def _end(ex):
    """Cancel what waits, SIGTERM the workers, SIGKILL those still there after STOP_GRACE."""
    procs = multiprocessing.active_children()
    ex.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.terminate()
    for proc in procs:
        proc.join(STOP_GRACE)
        if proc.exitcode is None:
            proc.kill()
            proc.join()


def worker_slices(count, largest):
    """
    Return slices of range(count) of at most ``largest`` plants, and at least one per core.

    So that a small batch (a 50-plant slice of a tune trial) still keeps every local
    worker busy.
    """
    return split(count, max(-(-count // largest), os.cpu_count() or 1))


def split(count, parts):
    """Return ``parts`` contiguous slices covering range(count), as even as possible."""
    edges = np.linspace(0, count, max(1, min(parts, count)) + 1).round().astype(int)
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]
