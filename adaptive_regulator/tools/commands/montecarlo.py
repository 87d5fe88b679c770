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
Monte-Carlo robustness check: N plants drawn from the parameter boxes.

    montecarlo [PARAMS.yaml ...] [--plants N] [--family NAME]
        [--duration S] [--seed S] [--chunk C] [--setpoint X Y] [--friction on|off]
        [--engine compiled|numpy|serial|pybullet] [--workers N | --scheduler tcp://HOST:PORT]

All N plants run in the batch library (adaptive_regulator/batch), in chunks of
--chunk.  For the two-link arm (model 'two_link') by default in its compiled
engine, with ``--engine numpy`` through the core's regulator.step on batched
arrays; ``--family`` picks what the plants vary (batch/families.py: a turned
camera, a bent tool, a wide length box, x_d across the workspace; default
'paper', the YAML's boxes).  For a URDF arm (model 'urdf') by default in the
'serial' engine, ``--engine pybullet`` in PyBullet with regulator.step; the
plants vary the link masses by the mass scale and the phi_J lengths in their
box, and with the controller's Fs box each joint's static friction in it
(batch/urdf_plants.py); x_d is the YAML's.
Every torque sample is checked against the controller's a-priori bound; the
command exits with status 1 if one exceeds it.  A NaN or Inf anywhere in a
plant's trace makes that plant a counted failure: it never counts as settled,
is left out of the peak / bound ratio, is listed in ``nonfinite_plants`` and
makes the command exit with status 1 (docs/comparison.md, "Non-finite traces").
Exit status 2: a bad input (the message names the parameter).
"""

import contextlib
import csv
import json
import sys
import time

import numpy as np

from ..lib.progress import Bar, compile_note
from ..lib.runs import new_run_dir
from ..lib.scenario import load_scenario
from ..lib.signals import stops_cleanly
from ...batch import families, two_link, urdf_plants
from ...batch.convergence import settle_times, steps_of
from ...batch.draws import BatchResult
from ...batch.figures import BoundExceeded, check_bound, report
from ...batch.simulate import check_engine, simulate
from ...batch.workers import pool
from ...core.bounds import torque_bound_per_joint
from ...core.errors import ConfigError
from ...nodes.arguments import (finite_float, non_negative_int, Parser, positive_float,
                                positive_int)


def parser():
    """Return the command's argument parser."""
    out = Parser(prog='montecarlo', description=__doc__.split('\n\n')[0])
    out.add_argument('params', nargs='*', default=['paper_two_link.yaml'],
                     help='parameter YAML (gains, boxes, dt, nominal masses)')
    out.add_argument('--plants', type=positive_int, default=10000)
    out.add_argument('--duration', type=positive_float, default=20.0, help='simulated time [s]')
    out.add_argument('--seed', type=non_negative_int, default=0)
    out.add_argument('--chunk', type=positive_int, default=5000, help='plants simulated at once')
    out.add_argument('--setpoint', type=finite_float, nargs=2, default=None,
                     help=f'x_d [m] of the two-link plants (default: {two_link.SETPOINT}; '
                     "a urdf arm keeps the YAML's)")
    out.add_argument('--friction', choices=('on', 'off'), default='on',
                     help='plants drawn with friction, or friction-free (default: %(default)s)')
    out.add_argument('--family', choices=tuple(families.FAMILIES), default='paper',
                     help='what the plants vary (docs/verdict.md; default: %(default)s)')
    out.add_argument('--engine', choices=('compiled', 'numpy', 'serial', 'pybullet'),
                     default=None,
                     help='two-link: compiled (the numba kernel, the default) or numpy '
                     '(regulator.step on batched arrays); urdf: serial (the numba kernel, the '
                     'default) or pybullet (PyBullet with regulator.step)')
    out.add_argument('--workers', type=positive_int, default=None,
                     help='local worker processes (default: one per core)')
    out.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                     help='run the plants on this Dask cluster instead')
    return out


def build(args):
    """Return (config, draw, dt, acceptance) of the command line; ConfigError on bad input."""
    setup = load_scenario(*args.params)
    if setup.mass_scale is not None:
        return urdf_build(setup, args)
    plant = setup.plant
    two_link.check_plant(setup.config, plant)
    setpoint = two_link.SETPOINT if args.setpoint is None else args.setpoint
    base, fam = setup.config.with_setpoint(setpoint), families.FAMILIES[args.family]
    config = families.controller_config(base, fam, plant.link_lengths)
    draw, acceptance = two_link.draw(base, plant.link_masses, args.plants,
                                     np.random.default_rng(args.seed), args.friction == 'on',
                                     fam, plant.link_lengths)
    return config, draw, setup.dt, acceptance


def urdf_build(setup, args):
    """Return build's values for a URDF arm: its own x_d, no reach test (acceptance 1)."""
    if args.setpoint is not None or args.family != 'paper':
        raise ConfigError('--setpoint' if args.setpoint is not None else '--family',
                          "applies to the two-link arm only; a urdf arm keeps the YAML's "
                          'setpoint and boxes')
    draw = urdf_plants.draw(setup.config, setup, args.plants, np.random.default_rng(args.seed),
                            args.friction == 'on')
    return setup.config, draw, setup.dt, 1.0


def run(config, draw, dt, args, engine, executor):
    """Simulate the draw in chunks of --chunk plants; return (result, settle, worst)."""
    steps, bound = steps_of(args.duration, dt), torque_bound_per_joint(config)
    start, parts, worst = time.perf_counter(), [], np.zeros(config.model.n)
    with Bar(len(draw), 'montecarlo', 'plant') as bar:
        if engine in ('compiled', 'serial'):
            bar.say(compile_note('first chunk'))
        for first in range(0, len(draw), args.chunk):
            sl = slice(first, min(first + args.chunk, len(draw)))
            part = simulate(config, draw.take(sl), dt, steps, engine, executor)
            worst = np.maximum(worst, check_bound(part.peak, bound, part.finite, first))
            parts.append(part)
            bar.step(f'plants {sl.start}-{sl.stop - 1}: t = {args.duration:5.1f} s, '
                     f'{time.perf_counter() - start:6.1f} s wall', sl.stop - sl.start)
    result = BatchResult.join(parts)
    return result, settle_times(result, dt, steps), worst


def write_plants(path, config, draw, result, settle):
    """Write plants.csv: each plant's truth and figures, one row per plant."""
    plants, n = draw.plants, config.model.n
    extra, tail = [], []            # the columns after 'finite'
    if isinstance(plants, urdf_plants.UrdfPlants):
        truth = [plants.mass_scale, plants.phi_j]
        columns = [f'mass_scale_{link}' for link in plants.links] + \
            [f'true_{name}' for name in plants.phi_j_names]
        if plants.coulomb is not None:          # drawn in the controller's Fs box
            truth.append(plants.coulomb)
            columns += [f'Fs{i + 1}' for i in range(n)]
    else:
        truth = [plants.lengths, plants.masses, plants.coulomb_friction]
        columns = ['L1', 'L2', 'm1', 'm2', 'Fs1', 'Fs2']
        if plants.kinematics is not None:       # the true [a1, a2, b1, b2] of the family
            extra.append(plants.kinematics)
            tail += [f'true_{name}' for name in config.model.phi_j_names]
        if plants.setpoints is not None:
            extra.append(plants.setpoints)
            tail += ['x_d1', 'x_d2']
    final = np.where(result.finite, result.final, np.inf)
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(columns + ['final_error_m', 'settle_time_s'] +
                        [f'peak_tau{i + 1}' for i in range(n)] + ['finite'] + tail)
        writer.writerows(np.column_stack(truth + [final, settle, result.peak,
                                                  result.finite] + extra).tolist())


@stops_cleanly
def main(argv=None):
    """Command-line entry point; returns 0, 1 for a failed run, 2 for a bad input."""
    args = parser().parse_args(argv)
    try:
        config, draw, dt, acceptance = build(args)
        with contextlib.ExitStack() as stack:
            engine = check_engine(args.engine, draw.plants)
            executor = None
            if engine != 'numpy':       # numpy steps the batch in this process, at once
                executor = stack.enter_context(pool(args.scheduler, args.workers))
            folder = new_run_dir('montecarlo')
            print(f'{args.plants} plants x {steps_of(args.duration, dt)} steps of {dt} s on '
                  f'{args.scheduler or "local worker processes"}; length draws accepted: '
                  f'{acceptance:.1%}', file=sys.stderr)
            start = time.perf_counter()
            result, settle, worst = run(config, draw, dt, args, engine, executor)
    except ConfigError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    except BoundExceeded as err:
        print(f'error: torque bound violated: {err}', file=sys.stderr)
        return 1
    wall = time.perf_counter() - start
    summary = {**report(result, settle, worst, args.duration),
               'duration_s': args.duration, 'dt_s': dt, 'seed': args.seed,
               'setpoint': config.setpoint.tolist(), 'friction': args.friction == 'on',
               'family': args.family, 'length_acceptance': acceptance, 'wall_time_s': wall,
               'plant_steps_per_s': args.plants * steps_of(args.duration, dt) / wall,
               'engine': engine, 'workers': args.scheduler or 'local'}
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
