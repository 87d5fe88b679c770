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
The one entry point of the library: simulate a Draw in the engine its plants support.

| engine   | plants       | law                           | where                      |
|----------|--------------|-------------------------------|----------------------------|
| compiled | TwoLinkBatch | DixonRegulator (numba kernel) | compiled.py                |
| numpy    | TwoLinkBatch | any controller (regulator.step)| loop.py                   |
| pybullet | UrdfPlants   | any controller (regulator.step)| loop.py, urdf_plants.py   |

In this process, or in pieces mapped over a concurrent.futures Executor
(workers.pool): each plant is independent of the others, so the result does not
depend on the split.
"""

from typing import NamedTuple

from . import compiled
from .draws import BatchResult
from .loop import closed_loop
from .two_link import at_setpoints, TwoLinkBatch
from .urdf_plants import UrdfPlants
from .workers import worker_slices
from ..core.errors import ConfigError
from ..core.regulator import DixonRegulator

# The engines each plant batch supports, the default first.
ENGINES = {TwoLinkBatch: ('compiled', 'numpy'), UrdfPlants: ('pybullet',)}
# Plants per piece handed to a worker, at most: a compiled piece is cheap to send, a
# PyBullet piece of 16 shares the Python overhead of the 7-joint regressors.
PIECE = {'compiled': compiled.PIECE, 'numpy': 256, 'pybullet': 16}


def engines(plants):
    """Return the engines that can run ``plants``, the default first."""
    return ENGINES[type(plants)]


def check_engine(engine, plants, controller=DixonRegulator):
    """
    Return the engine to use (None: the default); ConfigError('--engine') if it cannot run.

    The compiled kernel has the DixonRegulator law built in; any other controller
    (a baseline) runs in a Python engine.
    """
    supported = engines(plants)
    engine = engine or (supported[0] if controller is DixonRegulator else supported[-1])
    if engine not in supported:
        raise ConfigError('--engine', f'{type(plants).__name__} plants run in '
                          f'{" or ".join(supported)}, not {engine}')
    if engine == 'compiled' and controller is not DixonRegulator:
        raise ConfigError('--engine', 'the compiled engine runs DixonRegulator only; use '
                          '--engine numpy for another controller')
    return engine


def simulate(config, draw, dt, steps, engine=None, executor=None, controller=DixonRegulator):
    """
    Run the plants of ``draw`` for ``steps`` samples; return their BatchResult.

    ``controller(config, estimates)`` builds the law of a Python engine (default
    DixonRegulator, eqs. 11, 14-16); ``engine`` as check_engine; ``executor``
    (workers.pool), optional, runs pieces of at most PIECE[engine] plants, at least
    one per core.
    """
    engine = check_engine(engine, draw.plants, controller)
    if executor is None:
        return run_piece(Piece(engine, config, draw, dt, steps, controller, False))
    pieces = [Piece(engine, config, draw.take(sl), dt, steps, controller, True)
              for sl in worker_slices(len(draw), PIECE[engine])]
    return BatchResult.join(list(executor.map(run_piece, pieces)))


class Piece(NamedTuple):
    """What a worker runs: a slice of a draw, its engine and law; ``on_worker`` if remote."""

    engine: str
    config: object
    draw: object
    dt: float
    steps: int
    controller: object
    on_worker: bool


def run_piece(piece):
    """
    Run one Piece; return its BatchResult.

    A picklable top-level function, so any Executor (a Dask client's) can map it.
    On a worker, the compiled kernel runs on one thread: the workers share out the cores.
    """
    if piece.engine == 'compiled':
        if piece.on_worker:
            compiled.set_threads(1)
        return compiled.run_chunk(piece.config, piece.draw, piece.dt, piece.steps)
    config = piece.config
    if piece.engine == 'numpy':
        config = at_setpoints(config, piece.draw.plants)
    stepper = piece.draw.plants.start(config.model, piece.draw.q0, piece.dt)
    try:
        return closed_loop(piece.controller(config, piece.draw.estimates), stepper, piece.dt,
                           piece.steps)
    finally:
        stepper.close()
