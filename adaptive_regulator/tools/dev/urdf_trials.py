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
What a URDF tuning trial costs: PyBullet plants in pieces as `tune` makes them.

    python -m adaptive_regulator.tools.dev.urdf_trials PARAMS.yaml [--plants N]
        [--duration T] [--repeat R]

times N plants x T s of batch/urdf_plants.py's engine, in pieces of
simulate.PIECE['pybullet'] plants against one plant per piece, interleaved
(docs/tuning.md, "URDF arms").
"""

import argparse
import json
import os
import sys
import time

import numpy as np

from ..lib.scenario import load_scenario
from ...batch import urdf_plants
from ...batch.convergence import steps_of
from ...batch.simulate import PIECE, Piece, run_piece
from ...batch.workers import pool, worker_slices
from ...core.regulator import DixonRegulator


def main(argv=None):
    """Time trials of N plants x T s: chunks as tune makes them, against 1 plant each."""
    parser = argparse.ArgumentParser(prog='urdf_trials', description=main.__doc__)
    parser.add_argument('params', nargs='+', help='parameter YAML of a model: urdf arm')
    parser.add_argument('--plants', type=int, default=16)
    parser.add_argument('--duration', type=float, default=2.0, help='T [s]')
    parser.add_argument('--repeat', type=int, default=2, help='A/B pairs, interleaved')
    args = parser.parse_args(argv)
    setup = load_scenario(*args.params)
    if setup.mass_scale is None:
        parser.error("the model is not 'urdf'")
    draw = urdf_plants.draw(setup.config, setup, args.plants, np.random.default_rng(0))
    steps = steps_of(args.duration, setup.dt)

    def run(executor, steps, chunk):
        pieces = [Piece('pybullet', setup.config, draw.take(sl), setup.dt, steps,
                        DixonRegulator, True) for sl in worker_slices(len(draw), chunk)]
        return list(executor.map(run_piece, pieces))
    results = {'batched': [], 'one plant per chunk': []}
    with pool() as executor:
        run(executor, 2, 1)         # start the workers
        for _ in range(args.repeat):
            for name, chunk in (('batched', PIECE['pybullet']), ('one plant per chunk', 1)):
                start = time.perf_counter()
                run(executor, steps, chunk)
                results[name].append(time.perf_counter() - start)
    out = {'plants': args.plants, 'duration_s': args.duration, 'workers': os.cpu_count(),
           'load_average': os.getloadavg()[0]}
    for name, walls in results.items():
        out[name] = {'wall_s': walls, 'plant_steps_per_s': args.plants * steps / min(walls),
                     'wall_per_plant_second_s': min(walls) / (args.plants * args.duration)}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
