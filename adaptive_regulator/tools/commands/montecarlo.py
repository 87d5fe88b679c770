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
Monte-Carlo robustness check: N two-link plants drawn from the parameter boxes.

    montecarlo [PARAMS.yaml ...] [--plants N] [--family NAME]
        [--duration S] [--seed S] [--chunk C] [--setpoint X Y] [--friction on|off]
        [--engine compiled|numpy] [--workers N | --scheduler tcp://HOST:PORT]

All N plants run at once in the batch library (adaptive_regulator/batch): by
default in its compiled engine, with ``--engine numpy`` through the core's
regulator.step on batched arrays; the plant is the closed-form two-link arm.
``--family`` picks what the plants vary (batch/families.py: a turned camera,
a bent tool, a wide length box, x_d across the workspace; default 'paper',
the YAML's boxes).
Every torque sample is checked against the controller's a-priori bound; the
command exits with status 1 if one exceeds it.  A NaN or Inf anywhere in a
plant's trace makes that plant a counted failure: it never counts as settled,
is left out of the peak / bound ratio, is listed in ``nonfinite_plants`` and
makes the command exit with status 1 (docs/comparison.md, "Non-finite traces").
Exit status 2: a bad input (the message names the parameter).
"""

import argparse
import contextlib
import csv
import json
import sys
import time

import numpy as np

from ..lib.runs import new_run_dir
from ..lib.scenario import load_scenario
from ...batch import families, two_link
from ...batch.convergence import settle_times, steps_of
from ...batch.draws import BatchResult
from ...batch.figures import BoundExceeded, check_bound, report
from ...batch.simulate import simulate
from ...batch.workers import pool
from ...core.bounds import torque_bound_per_joint
from ...core.errors import ConfigError


def parser():
    """Return the command's argument parser."""
    out = argparse.ArgumentParser(prog='montecarlo', description=__doc__.split('\n\n')[0])
    out.add_argument('params', nargs='*', default=['paper_two_link.yaml'],
                     help='parameter YAML (gains, boxes, dt, nominal masses)')
    out.add_argument('--plants', type=int, default=10000)
    out.add_argument('--duration', type=float, default=20.0, help='simulated time [s]')
    out.add_argument('--seed', type=int, default=0)
    out.add_argument('--chunk', type=int, default=5000, help='plants simulated at once')
    out.add_argument('--setpoint', type=float, nargs=2, default=two_link.SETPOINT,
                     help='x_d [m] (default: %(default)s)')
    out.add_argument('--friction', choices=('on', 'off'), default='on',
                     help='plants drawn with friction, or friction-free (default: %(default)s)')
    out.add_argument('--family', choices=tuple(families.FAMILIES), default='paper',
                     help='what the plants vary (docs/verdict.md; default: %(default)s)')
    out.add_argument('--engine', choices=('compiled', 'numpy'), default='compiled',
                     help='compiled: the numba kernel (batch/compiled.py); numpy: '
                     'regulator.step on batched arrays (default: %(default)s)')
    out.add_argument('--workers', type=int, default=None,
                     help='local worker processes of the compiled engine (default: one '
                     'per core)')
    out.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                     help='run the compiled engine on this Dask cluster instead')
    return out


def build(args):
    """Return (config, draw, dt, acceptance) of the command line; ConfigError on bad input."""
    setup = load_scenario(*args.params)
    plant = setup.plant
    two_link.check_plant(setup.config, plant)
    base, fam = setup.config.with_setpoint(args.setpoint), families.FAMILIES[args.family]
    config = families.controller_config(base, fam, plant.link_lengths)
    draw, acceptance = two_link.draw(base, plant.link_masses, args.plants,
                                     np.random.default_rng(args.seed), args.friction == 'on',
                                     fam, plant.link_lengths)
    return config, draw, setup.dt, acceptance


def run(config, draw, dt, args, executor):
    """Simulate the draw in chunks of --chunk plants; return (result, settle, worst)."""
    steps, bound = steps_of(args.duration, dt), torque_bound_per_joint(config)
    start, parts, worst = time.perf_counter(), [], np.zeros(config.model.n)
    for first in range(0, len(draw), args.chunk):
        sl = slice(first, min(first + args.chunk, len(draw)))
        part = simulate(config, draw.take(sl), dt, steps, args.engine, executor)
        worst = np.maximum(worst, check_bound(part.peak, bound, part.finite, first))
        parts.append(part)
        print(f'plants {sl.start}-{sl.stop - 1}: t = {args.duration:5.1f} s, '
              f'{time.perf_counter() - start:6.1f} s wall', file=sys.stderr, flush=True)
    result = BatchResult.join(parts)
    return result, settle_times(result, dt, steps), worst


def write_plants(path, config, draw, result, settle):
    """Write plants.csv: each plant's truth and figures, one row per plant."""
    plants = draw.plants
    extra, columns = [], []
    if plants.kinematics is not None:       # the true [a1, a2, b1, b2] of the family
        extra.append(plants.kinematics)
        columns += [f'true_{name}' for name in config.model.phi_j_names]
    if plants.setpoints is not None:
        extra.append(plants.setpoints)
        columns += ['x_d1', 'x_d2']
    final = np.where(result.finite, result.final, np.inf)
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(['L1', 'L2', 'm1', 'm2', 'Fs1', 'Fs2', 'final_error_m',
                         'settle_time_s', 'peak_tau1', 'peak_tau2', 'finite'] + columns)
        writer.writerows(np.column_stack([plants.lengths, plants.masses,
                                          plants.coulomb_friction, final, settle,
                                          result.peak, result.finite] + extra).tolist())


def main(argv=None):
    """Command-line entry point; returns 0, 1 for a failed run, 2 for a bad input."""
    args = parser().parse_args(argv)
    if args.plants < 1 or args.chunk < 1 or (args.workers is not None and args.workers < 1):
        parser().error('--plants, --chunk and --workers must be >= 1')
    try:
        config, draw, dt, acceptance = build(args)
        with contextlib.ExitStack() as stack:
            executor = None
            if args.engine == 'compiled':
                executor = stack.enter_context(pool(args.scheduler, args.workers))
            folder = new_run_dir('montecarlo')
            print(f'{args.plants} plants x {steps_of(args.duration, dt)} steps of {dt} s on '
                  f'{args.scheduler or "local worker processes"}; length draws accepted: '
                  f'{acceptance:.1%}', file=sys.stderr)
            start = time.perf_counter()
            result, settle, worst = run(config, draw, dt, args, executor)
    except ConfigError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    except BoundExceeded as err:
        print(f'error: torque bound violated: {err}', file=sys.stderr)
        return 1
    wall = time.perf_counter() - start
    summary = {**report(result, settle, worst, args.duration),
               'duration_s': args.duration, 'dt_s': dt, 'seed': args.seed,
               'setpoint': list(args.setpoint), 'friction': args.friction == 'on',
               'family': args.family, 'length_acceptance': acceptance, 'wall_time_s': wall,
               'plant_steps_per_s': args.plants * steps_of(args.duration, dt) / wall,
               'engine': args.engine, 'workers': args.scheduler or 'local'}
    (folder / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    write_plants(folder / 'plants.csv', config, draw, result, settle)
    print(json.dumps(summary, indent=2))
    print(f'{wall:.1f} s wall, {summary["plant_steps_per_s"]:.3g} plant-steps/s; converged '
          f'{summary["converged_fraction"]:.1%}; worst peak / bound '
          f'{np.round(worst, 3).tolist()}', file=sys.stderr)
    if not result.finite.all():
        print(f'error: {summary["nonfinite_plants"]} plants had a NaN or Inf in their trace '
              f'(first: {summary["nonfinite_first"]}); they count as failures', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
