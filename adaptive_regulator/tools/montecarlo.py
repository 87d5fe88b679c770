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
        [--engine compiled|numpy]

All N plants run at once: by default in the compiled engine of
tools/engine.py (numba; the same loop written per component), with
``--engine numpy`` through the core's regulator.step on batched arrays (one
row per plant); the plant is the closed-form two-link arm of PlanarPlant.
``--family`` picks what the plants vary (tools/families.py: a turned camera,
a bent tool, a wide length box, x_d across the workspace; default 'paper',
the YAML's boxes).
Every torque sample is checked against the controller's a-priori bound;
the command exits with status 1 if one exceeds it.  A NaN or Inf anywhere
in a plant's trace makes that plant a counted failure: it never counts as
settled, is left out of the peak / bound ratio, is listed in
``nonfinite_plants`` and makes the command exit with status 1
(docs/comparison.md, "Non-finite traces").
"""

import argparse
import contextlib
import csv
from dataclasses import dataclass, replace
import functools
import json
import sys
import time
from typing import NamedTuple

import numpy as np

from . import engine as compiled, families
from .runs import new_run_dir
from .scenario import load_scenario
from .workers import pool
from ..core.bounds import torque_bound_per_joint
from ..core.errors import ConfigError
from ..core.models import TwoLinkArm
from ..core.regulator import DixonRegulator, Estimates

# True masses: uniform in this range times the sim section's link_masses (the
# law does not use them, and the paper gives none).
MASS_RANGE = (0.5, 2.0)
# Drawn lengths must put x_d at least this far [m] inside their workspace.
REACH_MARGIN = 0.1
# |x_d| = 1.3 m lies inside the workspace of most of the Sec. V length box; the
# paper's x_d (2.60 m) is reachable only from its 3.0 m corner.
SETPOINT = (1.2, 0.5)
PAPER = families.FAMILIES['paper']
# Converged: |e| < 1 mm from the settle time on, for at least the last HOLD seconds.
TOLERANCE, HOLD = 1e-3, 1.0


class BoundExceeded(RuntimeError):
    """A torque sample exceeded the controller's a-priori bound."""


class Outcome(NamedTuple):
    """Per-plant results of ``run``; ``finite`` is False where the trace held a NaN or Inf."""

    final: np.ndarray
    settle: np.ndarray
    peak: np.ndarray
    finite: np.ndarray
    worst: np.ndarray


@dataclass(frozen=True)
class TwoLinkBatch:
    """
    N horizontal two-link arms of uniform rods, eq. (2), stepped at once.

    lengths, masses, coulomb_friction are (N, 2).  M(q) = [[c0 + 2 c1 cos q2,
    c2 + c1 cos q2], [c2 + c1 cos q2, c2]] with c0 = m1 L1^2 / 3 + m2 L1^2 + c2,
    c1 = m2 L1 L2 / 2, c2 = m2 L2^2 / 3; friction F_s sgn(qdot) with sgn(0) = 0
    and the semi-implicit Euler step of PlanarPlant ('sign' model).  ``kinematics``
    (N, p2), optional, is the true phi_J in the controller model's layout when it is
    not the lengths (a turned camera, a bent tool: tools/families.py); ``setpoints``
    (N, 2), optional, a per-plant x_d.
    """

    lengths: np.ndarray
    masses: np.ndarray
    coulomb_friction: np.ndarray
    kinematics: np.ndarray = None
    setpoints: np.ndarray = None

    def __post_init__(self):
        """Precompute the constant inertia coefficients c0, c1, c2."""
        (l1, l2), (m1, m2) = self.lengths.T, self.masses.T
        c2 = m2 * l2 ** 2 / 3
        object.__setattr__(self, '_c', (m1 * l1 ** 2 / 3 + m2 * l1 ** 2 + c2,
                                        m2 * l1 * l2 / 2, c2))

    def __getitem__(self, index):
        """Return the plants selected by ``index`` (a slice or index array)."""
        def pick(values):
            return None if values is None else values[index]
        return TwoLinkBatch(self.lengths[index], self.masses[index],
                            self.coulomb_friction[index], pick(self.kinematics),
                            pick(self.setpoints))

    def step(self, q, qdot, tau, dt):
        """Advance every arm one step of dt; return the new (q, qdot)."""
        c0, c1, c2 = self._c
        cos2, sin2 = np.cos(q[:, 1]), np.sin(q[:, 1])
        m12 = c2 + c1 * cos2
        m11 = c0 + 2 * c1 * cos2
        h = c1 * sin2
        w1, w2 = qdot[:, 0], qdot[:, 1]
        r = tau - self.coulomb_friction * np.sign(qdot)
        r1 = r[:, 0] + h * (2 * w1 + w2) * w2           # minus the Coriolis/centripetal bias
        r2 = r[:, 1] - h * w1 * w1
        det = m11 * c2 - m12 * m12
        acc = np.stack([c2 * r1 - m12 * r2, m11 * r2 - m12 * r1], axis=1) / det[:, None]
        qdot = qdot + dt * acc
        return q + dt * qdot, qdot


def advance(controller, plants, q, qdot, dt, first=False):
    """One closed-loop sample: measure x, compute tau, step the plants; return q, qdot, tau, e."""
    truth = plants.lengths if plants.kinematics is None else plants.kinematics
    x = controller.config.model.forward_kinematics(q, truth)
    tau, e = controller.step(q, qdot, x, 0.0 if first else dt)
    q, qdot = plants.step(q, qdot, tau, dt)
    return q, qdot, tau, e


def draw(config, sim_masses, count, rng, friction=True, fam=PAPER, sim_lengths=None):
    """
    Return (plants, estimates, q0, acceptance) for ``count`` random plants of family ``fam``.

    Lengths and friction are uniform in the estimate boxes (the truth may be
    anywhere in them; the length box is the family's, tools/families.py), lengths
    rejected unless x_d is REACH_MARGIN inside the workspace (for a family with an
    x_d per plant: unless both links exceed REACH_MARGIN, so that the workspace has an
    inside); masses per MASS_RANGE; estimates uniform in the boxes; q0 uniform in
    [-pi, pi)^2, at rest.  Then the family's draws: the true phi_J of a turned camera
    or bent tool, the per-plant x_d.
    ``config`` is the two-link one; the estimates come in the layout of
    families.controller_config(config, fam, sim_lengths) (``sim_lengths``: the
    sim's, for a family that scales the box).
    """
    lower, upper = families.length_box(config, fam, sim_lengths)
    reach = np.linalg.norm(config.setpoint)
    accepted, tried = [], 0
    while sum(len(a) for a in accepted) < count:
        lengths = rng.uniform(lower, upper, (count, 2))
        tried += count
        if fam.setpoints:
            ok = lengths.min(1) > REACH_MARGIN
        else:
            ok = ((np.abs(lengths[:, 0] - lengths[:, 1]) + REACH_MARGIN <= reach)
                  & (reach <= lengths.sum(1) - REACH_MARGIN))
        accepted.append(lengths[ok])
    acceptance = sum(len(a) for a in accepted) / tried
    lengths = np.concatenate(accepted)[:count]
    masses = np.asarray(sim_masses) * rng.uniform(*MASS_RANGE, (count, 2))
    fs = rng.uniform(config.phi_box.lower, config.phi_box.upper, (count, 2))
    if not friction:
        if not config.phi_box.contains(np.zeros(2)):
            raise ValueError('phi_lower: a friction-free plant lies outside the phi box')
        fs = np.zeros_like(fs)
    estimates = Estimates(rng.uniform(config.phi_box.lower, config.phi_box.upper, (count, 2)),
                          families.straight(fam, rng.uniform(lower, upper, (count, 2))))
    q0 = rng.uniform(-np.pi, np.pi, (count, 2))
    kinematics = families.true_kinematics(fam, lengths, rng)
    x_d = families.setpoints(lengths, REACH_MARGIN, rng) if fam.setpoints else None
    return TwoLinkBatch(lengths, masses, fs, kinematics, x_d), estimates, q0, acceptance


def at_setpoints(config, plants):
    """Return ``config`` with the plants' own x_d (N, 2) as its setpoint, if they have one."""
    if plants.setpoints is None:
        return config
    return replace(config, setpoint=plants.setpoints)


def run_chunk(controller, plants, q0, dt, steps, progress=None):
    """
    Run one chunk; return (final |e|, last sample index with |e| >= 1 mm, peak |tau|, finite).

    ``finite`` (N,) is False for a plant whose trace held a NaN or Inf: a NaN
    error is not >= 1 mm, so without it such a plant would read as settled.
    np.maximum propagates NaN into the peak, an Inf stays there, and a
    non-finite q, qdot or estimate makes e or tau non-finite at the next sample.
    """
    q, qdot = q0.copy(), np.zeros_like(q0)
    last_above = np.full(len(q0), -1)
    peak = np.zeros_like(q0)
    finite = np.ones(len(q0), dtype=bool)
    report_every = max(1, int(round(5.0 / dt)))
    with np.errstate(over='ignore', invalid='ignore', divide='ignore'):   # counted in finite
        for k in range(steps):
            q, qdot, tau, e = advance(controller, plants, q, qdot, dt, first=k == 0)
            np.maximum(peak, np.abs(tau), out=peak)
            err = np.hypot(e[:, 0], e[:, 1])
            last_above[err >= TOLERANCE] = k
            finite &= np.isfinite(err)
            if progress and k % report_every == 0:
                progress(k * dt)
    finite &= np.isfinite(peak).all(1) & np.isfinite(q).all(1) & np.isfinite(qdot).all(1)
    return err, last_above, peak, finite


def check_bound(peak, bound, offset=0, finite=None):
    """
    Raise BoundExceeded naming the worst sample if any peak |tau| exceeds ``bound``.

    Returns the worst peak / bound per joint over the plants marked ``finite``
    (all by default); the others are failures counted apart (run_chunk).
    """
    if finite is None:
        finite = np.ones(len(peak), dtype=bool)
    ratio = np.where(finite[:, None], peak, 0.0) / bound
    if np.any(ratio > 1.0):
        i, j = np.unravel_index(np.argmax(ratio), ratio.shape)
        raise BoundExceeded(f'plant {offset + i}, joint {j + 1}: |tau| = {peak[i, j]:.3f} N m '
                            f'exceeds the a-priori bound {bound[j]:.3f} N m '
                            f'({int(np.sum(np.any(ratio > 1.0, axis=1)))} plants in this chunk)')
    return ratio.max(axis=0)


def run(config, plants, estimates, q0, dt, duration, chunk, controller_class=DixonRegulator,
        progress=None, engine='numpy', executor=None):
    """
    Simulate every plant for ``duration``, ``chunk`` plants at a time.

    ``engine`` 'numpy' runs regulator.step on batched arrays (``controller_class``),
    'compiled' the numba kernel of tools/engine.py (the same loop, DixonRegulator only),
    in this process or, given ``executor`` (tools/workers.py), in pieces of
    engine.PIECE plants on its workers.

    Returns per-plant arrays (final_error, settle_time (nan if never), peak_tau,
    finite) and the worst peak / bound ratio per joint over the finite plants.
    A plant with a non-finite trace has settle_time nan and final_error inf.
    Raises BoundExceeded.
    """
    count, steps = len(q0), int(round(duration / dt)) + 1
    t = np.arange(steps) * dt
    final, settle, peak = np.empty(count), np.empty(count), np.empty((count, 2))
    finite = np.empty(count, dtype=bool)
    worst = np.zeros(2)
    for start in range(0, count, chunk):
        sl = slice(start, min(start + chunk, count))
        est = Estimates(estimates.phi_hat[sl], estimates.phi_j_hat[sl])
        if engine == 'compiled':
            if controller_class is not DixonRegulator:
                raise ValueError('engine: the compiled engine runs DixonRegulator only')
            args = (config, plants[sl], est, q0[sl], dt, steps)
            final[sl], last_above, peak[sl], finite[sl], _ = (
                compiled.run_chunk(*args) if executor is None else
                compiled.run_pieces(executor, *args))
            bound = torque_bound_per_joint(config)
            if progress:
                progress(sl, duration)
        else:
            ctrl = controller_class(at_setpoints(config, plants[sl]), est)
            final[sl], last_above, peak[sl], finite[sl] = run_chunk(
                ctrl, plants[sl], q0[sl], dt, steps,
                progress and functools.partial(progress, sl))
            bound = ctrl.torque_bound()
        worst = np.maximum(worst, check_bound(peak[sl], bound, start, finite[sl]))
        settle[sl] = [np.nan if k + 1 >= steps else t[k + 1] for k in last_above]
    settle[~finite] = np.nan
    final[~finite] = np.inf
    return Outcome(final, settle, peak, finite, worst)


def report(final, settle, worst, duration, finite=None):
    """Return the summary figures of a run; a non-finite plant is never converged."""
    finite = np.isfinite(final) if finite is None else np.asarray(finite)
    converged = (settle <= duration - HOLD) & finite
    pct = (5, 50, 95, 100)
    settle_pct = np.percentile(settle[converged], pct).tolist() if converged.any() \
        else [None] * len(pct)
    return {'plants': int(len(final)),
            'converged_fraction': float(converged.mean()),
            'settle_time_percentiles_s': dict(zip(map(str, pct), settle_pct)),
            'final_error_percentiles_mm': dict(zip(      # over the finite plants
                map(str, pct), (1000 * np.percentile(final[finite], pct)).tolist()
                if finite.any() else [None] * len(pct))),
            'worst_peak_over_bound': worst.tolist(),
            'nonfinite_plants': int(np.sum(~finite)),
            'nonfinite_first': [int(i) for i in np.flatnonzero(~finite)[:10]]}


def main(argv=None):
    """Command-line entry point; returns the process exit code."""
    parser = argparse.ArgumentParser(prog='montecarlo',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('params', nargs='*', default=['paper_two_link.yaml'],
                        help='parameter YAML (gains, boxes, dt, nominal masses)')
    parser.add_argument('--plants', type=int, default=10000)
    parser.add_argument('--duration', type=float, default=20.0, help='simulated time [s]')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--chunk', type=int, default=5000, help='plants simulated at once')
    parser.add_argument('--setpoint', type=float, nargs=2, default=SETPOINT,
                        help='x_d [m] (default: %(default)s)')
    parser.add_argument('--friction', choices=('on', 'off'), default='on',
                        help='plants drawn with friction, or friction-free (default: %(default)s)')
    parser.add_argument('--family', choices=tuple(families.FAMILIES), default='paper',
                        help='what the plants vary (docs/verdict.md; default: %(default)s)')
    parser.add_argument('--engine', choices=('compiled', 'numpy'), default='compiled',
                        help='compiled: the numba kernel (tools/engine.py); numpy: '
                        'regulator.step on batched arrays (default: %(default)s)')
    parser.add_argument('--workers', type=int, default=None,
                        help='local worker processes of the compiled engine (default: one '
                        'per core)')
    parser.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                        help='run the compiled engine on this Dask cluster instead')
    args = parser.parse_args(argv)
    if args.plants < 1 or args.chunk < 1 or (args.workers is not None and args.workers < 1):
        parser.error('--plants, --chunk and --workers must be >= 1')
    try:
        config, _, plant, _, _, dt, *_ = load_scenario(*args.params)
        if not isinstance(config.model, TwoLinkArm):
            raise ValueError("model: the Monte-Carlo plant is the 'two_link' arm")
        if plant.friction_model != 'sign' or plant.gravity or np.any(plant.viscous_friction):
            raise ValueError("friction_model: the Monte-Carlo plant is horizontal, with 'sign' "
                             'Coulomb friction only')
        base, fam = config.with_setpoint(args.setpoint), families.FAMILIES[args.family]
        config = families.controller_config(base, fam, plant.link_lengths)
        plants, estimates, q0, acceptance = draw(base, plant.link_masses, args.plants,
                                                 np.random.default_rng(args.seed),
                                                 args.friction == 'on', fam, plant.link_lengths)
    except ValueError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    run_folder = new_run_dir('montecarlo')
    steps = int(round(args.duration / dt)) + 1
    print(f'{args.plants} plants x {steps} steps of {dt} s; length draws accepted: '
          f'{acceptance:.1%}', file=sys.stderr)
    start = time.perf_counter()

    def progress(sl, sim_t):
        print(f'plants {sl.start}-{sl.stop - 1}: t = {sim_t:5.1f} s, '
              f'{time.perf_counter() - start:6.1f} s wall', file=sys.stderr, flush=True)

    try:
        with contextlib.ExitStack() as stack:
            executor = None
            if args.engine == 'compiled':
                executor = stack.enter_context(pool(args.scheduler, args.workers))
                print(f'compiled engine on {args.scheduler or "local worker processes"}',
                      file=sys.stderr)
            final, settle, peak, finite, worst = run(
                config, plants, estimates, q0, dt, args.duration, args.chunk,
                progress=progress, engine=args.engine, executor=executor)
    except BoundExceeded as err:
        print(f'error: torque bound violated: {err}', file=sys.stderr)
        return 1
    except ConfigError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    wall = time.perf_counter() - start
    summary = {**report(final, settle, worst, args.duration, finite),
               'duration_s': args.duration,
               'dt_s': dt, 'seed': args.seed, 'setpoint': list(args.setpoint),
               'friction': args.friction == 'on', 'family': args.family,
               'length_acceptance': acceptance,
               'wall_time_s': wall, 'plant_steps_per_s': args.plants * steps / wall,
               'engine': args.engine, 'workers': args.scheduler or 'local'}
    (run_folder / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    with open(run_folder / 'plants.csv', 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        extra, columns = [], []
        if plants.kinematics is not None:       # the true [a1, a2, b1, b2] of the family
            extra.append(plants.kinematics)
            columns += [f'true_{name}' for name in config.model.phi_j_names]
        if plants.setpoints is not None:
            extra.append(plants.setpoints)
            columns += ['x_d1', 'x_d2']
        writer.writerow(['L1', 'L2', 'm1', 'm2', 'Fs1', 'Fs2', 'final_error_m',
                         'settle_time_s', 'peak_tau1', 'peak_tau2', 'finite'] + columns)
        writer.writerows(np.column_stack([plants.lengths, plants.masses,
                                          plants.coulomb_friction, final, settle,
                                          peak, finite] + extra).tolist())
    print(json.dumps(summary, indent=2))
    print(f'{wall:.1f} s wall, {summary["plant_steps_per_s"]:.3g} plant-steps/s; converged '
          f'{summary["converged_fraction"]:.1%}; worst peak / bound '
          f'{np.round(worst, 3).tolist()}', file=sys.stderr)
    if not finite.all():
        print(f'error: {summary["nonfinite_plants"]} plants had a NaN or Inf in their trace '
              f'(first: {summary["nonfinite_first"]}); they count as failures', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
