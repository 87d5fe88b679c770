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
Gain tuning over the uncertainty boxes: the gains that settle most plants inside the limits.

    tune PARAMS.yaml [MORE.yaml ...] [--plants N] [--holdout N] [--duration T]
        [--trials K] [--seed S] [--setpoint X Y] [--friction on|off|both] [--nominal]
        [--family NAME] [--workers N | --scheduler tcp://HOST:PORT]

Optuna's CMA-ES sampler (seeded: same seed, same result) searches kp per task
axis, kv per joint, epsilon, Gamma0 and Gamma1 per entry, all on log scales
(docs/tuning.md).  A candidate whose a-priori bound (core/bounds.py) exceeds
effort_limits is never simulated: it scores below every feasible one, by its
excess.  The others run on N plants drawn as `montecarlo` draws them (of one
scenario family, tools/families.py), in the compiled engine (tools/engine.py)
on local worker processes or a Dask cluster (tools/workers.py), in slices
after each of which a poor trial is pruned; the objective is the fraction
that settle to 1 mm within T (the
smaller over both friction cases with --friction both), then the p95 settle
time.  The best set is reported on held-out draws of another seed, beside
the input gains and the static-Jacobian baseline (tools/baselines.py) with the
tuned gains, and written to a run folder: tuned.yaml, tune.md, tune.png and
trials.jsonl.  Models: 'two_link' (the Monte-Carlo plant) and 'urdf', whose plants
are drawn from the mass and length boxes and run in PyBullet (tools/urdf_trials.py).
"""

import argparse
from dataclasses import replace
import json
import sys
import time
import warnings

import numpy as np
import optuna
import yaml

from . import engine, families, montecarlo, urdf_trials
from .runs import new_run_dir
from .scenario import find_config, load_scenario
from .workers import join, pool, split, take
from ..core.bounds import bound_breakdown
from ..core.errors import ConfigError
from ..core.models import TwoLinkArm
from ..core.regulator import Estimates

# Log-scale search ranges (docs/tuning.md).  A Gamma at its lower end is adaptation off:
# over T = 20 s it moves an estimate by far less than its box.
RANGES = {'kp': (1.0, 1e3), 'kv': (1e-2, 1e3), 'epsilon': (1e-4, 1e3),
          'gamma_dynamic': (1e-4, 1e5), 'gamma_kinematic': (1e-9, 1e1)}
GAINS = tuple(RANGES)
HELD_OUT_SEED_OFFSET = 1_000_003        # the held-out draw's seed: --seed + this
TRIALS = 500            # the default budget: 500 trials on 500 plants (docs/tuning.md)
STAGES = 5              # slices of the search draw, each followed by a pruning decision
KEEP_PERCENT = 25.0     # a trial below the best quarter at a slice is pruned ...
PRUNE_AFTER = 10        # ... once this many trials have finished (docs/tuning.md)


def gain_sizes(config):
    """Return {gain: entries}: kp per task axis, kv per joint, one epsilon, Gammas per entry."""
    return {'kp': config.model.m, 'kv': config.model.n, 'epsilon': 1,
            'gamma_dynamic': config.model.p, 'gamma_kinematic': config.model.p2}


def ranges(config, fixed=()):
    """
    Return {parameter name: (lower, upper)} of the search, per entry; none for ``fixed`` gains.

    The upper ends of kp and kv are cut to what the limits can hold at all (the bound
    is at least dynamic + kv, and at least dynamic + ||Kp|| kinematic per unit): a
    value above them could never be feasible.  A cut never goes below the lower end.
    """
    sizes = gain_sizes(config)
    b = bound_breakdown(config)
    room = None if config.effort_limits is None else config.effort_limits - b.dynamic
    out = {}
    for name, size in sizes.items():
        if name in fixed:
            continue
        lo, hi = RANGES[name]
        for i in range(size):
            upper = hi
            if room is not None and name == 'kv':
                upper = min(hi, room[i])
            if room is not None and name == 'kp':
                per_unit = b.kinematic_per_kp
                upper = min(hi, float(np.min(np.where(per_unit > 0, room / np.where(
                    per_unit > 0, per_unit, 1.0), np.inf))))
            out[f'{name}_{i}' if size > 1 else name] = (lo, max(lo * 1.0001, upper))
    return out


def sample(trial, config, fixed=None):
    """Return the gains of one Optuna trial as {name: array}; ``fixed`` ones as given."""
    values = {key: trial.suggest_float(key, lo, hi, log=True)
              for key, (lo, hi) in ranges(config, fixed or {}).items()}
    return _gains_from(values, config, fixed)


def _gains_from(values, config, fixed=None):
    """Return {gain: array} from Optuna's flat {name or name_i: value}, plus ``fixed``."""
    sizes = gain_sizes(config)
    fixed = fixed or {}
    return {name: np.asarray(fixed[name], float) if name in fixed else
            np.array([values[name] if size == 1 else values[f'{name}_{i}']
                      for i in range(size)]) for name, size in sizes.items()}


def _flat(gains, box):
    """Return Optuna's flat {name or name_i: value} of ``gains``, clipped into ``box``."""
    out = {}
    for name, values in gains.items():
        values = np.ravel(values)
        keys = [name] if len(values) == 1 else [f'{name}_{i}' for i in range(len(values))]
        out.update({k: float(np.clip(v, *box[k])) for k, v in zip(keys, values) if k in box})
    return out


def with_gains(config, gains):
    """Return ``config`` with kp, kv, epsilon, Gamma0, Gamma1 from ``gains``."""
    return replace(config, kp=np.asarray(gains['kp'], float), kv=np.asarray(gains['kv'], float),
                   epsilon=float(np.ravel(gains['epsilon'])[0]),
                   gamma_dynamic=np.asarray(gains['gamma_dynamic'], float),
                   gamma_kinematic=np.asarray(gains['gamma_kinematic'], float))


def gains_of(config):
    """Return the gains of ``config`` as {name: list}."""
    return {'kp': config.kp.tolist(), 'kv': config.kv.tolist(), 'epsilon': [config.epsilon],
            'gamma_dynamic': config.gamma_dynamic.tolist(),
            'gamma_kinematic': config.gamma_kinematic.tolist()}


def simulate(config, draw, dt, steps, executor=None):
    """
    Run the plants of ``draw`` for ``steps`` samples; return engine.run_chunk's result.

    Two-link plants run in the compiled engine, URDF plants in PyBullet
    (tools/urdf_trials.py); in this process, or in pieces mapped over ``executor``
    (tools/workers.py): the result is the same.
    """
    plants, est, q0 = draw
    if isinstance(plants, urdf_trials.UrdfPlants):
        return urdf_trials.run(config, plants, est, q0, dt, steps, executor)
    if executor is None:
        return engine.run_chunk(config, plants, est, q0, dt, steps)
    return engine.run_pieces(executor, config, plants, est, q0, dt, steps)


def figures(config, draw, result, dt, duration):
    """
    Return the figures of one simulated ``draw`` (``result`` of simulate) over ``duration``.

    converged: |e| < 1 mm from the settle time on, for at least the last HOLD s, with a
    finite trace (montecarlo.report); settle: settle times [s] (nan: never).
    """
    est = draw[1]
    steps = int(round(duration / dt)) + 1
    final, last, peak, finite, est_end = result
    settle = np.where(last + 1 >= steps, np.nan, (last + 1) * dt)
    settle[~finite] = np.nan
    converged = (settle <= duration - montecarlo.HOLD) & finite
    bound = bound_breakdown(config).total
    worst = (np.where(finite[:, None], peak, 0.0) / bound).max(axis=0)
    times = settle[converged]
    return {'converged': float(converged.mean()), 'settle': settle,
            'p50': float(np.percentile(times, 50)) if times.size else None,
            'p95': float(np.percentile(times, 95)) if times.size else None,
            'worst_peak_over_bound': worst.tolist(), 'nonfinite': int((~finite).sum()),
            'moved_phi': _moved(est.phi_hat, est_end.phi_hat, config.phi_box),
            'moved_phi_j': _moved(est.phi_j_hat, est_end.phi_j_hat, config.phi_j_box)}


def evaluate(config, draw, dt, duration, executor=None):
    """Run the plants of ``draw`` (plants, estimates, q0) for ``duration``; return figures."""
    steps = int(round(duration / dt)) + 1
    return figures(config, draw, simulate(config, draw, dt, steps, executor), dt, duration)


def _moved(start, end, box):
    """Return the mean |change| of each estimate over the run, as a fraction of its box."""
    width = np.where(box.upper > box.lower, box.upper - box.lower, 1.0)
    change = np.abs(end - start) / width
    return np.nanmean(np.where(np.isfinite(change), change, np.nan), axis=0).tolist()


def score(each, duration, plants):
    """
    Return the objective to maximise over the draws' figures ``each`` (one per draw).

    The smallest converged fraction of the draws first (one set that settles every
    draw), then (less) the largest p95 settle time: its term is below half a plant's
    worth (0.5 / plants), so a set that settles one more plant always ranks higher.
    """
    p95 = max(duration if f['p95'] is None else f['p95'] for f in each)
    return min(f['converged'] for f in each) - 0.5 / plants * p95 / duration


def static(config, draw, friction_guess):
    """Return (config, draw) of the static-Jacobian baseline: Gamma0 = Gamma1 = 0 (held)."""
    plants, est, q0 = draw
    phi = est.phi_hat if friction_guess else np.zeros_like(est.phi_hat)
    if not friction_guess and not config.phi_box.contains(np.zeros(config.model.p)):
        return None
    held = replace(config, gamma_dynamic=np.zeros(config.model.p),
                   gamma_kinematic=np.zeros(config.model.p2))
    return held, (plants, Estimates(phi, est.phi_j_hat), q0)


def nominal_draw(plant, estimates, q0, fam=montecarlo.PAPER, phi_j_box=None):
    """
    Return the YAML's own nominal scenario (the sim: plant, the initial estimates) as a draw.

    In a family's layout (tools/families.py): camera and tool straight (b = 0), the
    length estimate clipped into the family's ``phi_j_box``.
    """
    lengths = plant.link_lengths[None]
    phi_j = families.straight(fam, estimates.phi_j_hat[None])
    return (montecarlo.TwoLinkBatch(lengths, plant.link_masses[None],
                                    plant.coulomb_friction[None],
                                    families.straight(fam, lengths)),
            Estimates(estimates.phi_hat[None],
                      phi_j if phi_j_box is None else phi_j_box.clip(phi_j)), q0[None])


def adaptation_kept(gains, moved=None):
    """
    Return a sentence per Gamma entry: kept, or at its lower end (adaptation off).

    ``moved`` ({'gamma_dynamic': [...], 'gamma_kinematic': [...]}, optional) is the mean
    change of each estimate over T as a fraction of its box: below 1 % the adaptation is
    in effect off even above the lower end.
    """
    out = []
    for name in ('gamma_dynamic', 'gamma_kinematic'):
        lo, hi = RANGES[name]
        for i, value in enumerate(gains[name]):
            decades = np.log10(value / lo)
            state = 'at its lower end: adaptation off' if decades < 1.0 else \
                f'{decades:.1f} decades above the lower end: kept'
            if moved is not None and decades >= 1.0:
                share = moved[name][i]
                state += (f', and the estimate moves {share:.1%} of its box over T'
                          + (': in effect off' if share < 0.01 else ''))
            out.append(f'{name}[{i}] = {value:.3g} ({state})')
    return out


class Progress:
    """Prints one line per trial: trials done (pruned), best so far, time left."""

    def __init__(self, trials, stream=None, timeout=None):
        self.trials, self.stream, self.timeout = trials, stream, timeout
        self.start = time.perf_counter()

    def __call__(self, study, trial):
        """Optuna callback after each trial."""
        done = len(study.trials)
        elapsed = time.perf_counter() - self.start
        pruned = sum(t.state == optuna.trial.TrialState.PRUNED for t in study.trials)
        complete = [t for t in study.trials if t.user_attrs.get('feasible')
                    and t.state == optuna.trial.TrialState.COMPLETE]
        best = max(complete, key=lambda t: t.value) if complete else None
        text = (f'best {best.user_attrs["converged"]:.1%} settled, p95 '
                f'{fmt(best.user_attrs["p95"])} s (trial {best.number})') if best else \
            'no feasible trial finished yet'
        left = elapsed / done * (self.trials - done)
        if self.timeout is not None:
            left = max(0.0, min(left, self.timeout - elapsed))
        print(f'trial {done}/{self.trials} ({pruned} pruned): {text}; {elapsed:.0f} s '
              f'elapsed, about {left:.0f} s left',
              file=self.stream or sys.stderr, flush=True)


def fmt(value):
    """Return a figure to 2 decimals, or 'n/a' for None (never settled)."""
    return 'n/a' if value is None else f'{value:.2f}'


def search(config, draws, dt, duration, trials, seed, log, progress=None, executor=None,
           stages=STAGES, fixed=None, start=(), candidates=(), timeout=None):
    """
    Run the Optuna study over ``draws`` (one per friction case); return (gains, study).

    ``fixed`` ({gain: values}) are not searched (tools/verdict.py switches an adaptation
    off with a Gamma of 0).  ``start`` (gain sets) are tried first, after the input gains;
    CMA-ES's initial mean is the first of them (else the centre of the ranges).
    ``candidates`` (gain sets) are tried next, without moving that mean.
    ``timeout`` [s] ends the study after the trial running at that wall time (Optuna's
    ``optimize(timeout=)``), even before ``trials``.

    ``log`` gets one dict per trial (trials.jsonl).  Infeasible candidates (bound over
    the limits) are scored below every feasible one, without simulation.  A feasible
    one runs its plants in ``stages`` slices; after each, Optuna's PercentilePruner
    stops it if its score so far is below the best quarter of the earlier trials at that
    slice (docs/tuning.md, "Pruning").
    """
    plants = len(draws[0][2])
    limits = config.effort_limits
    steps = int(round(duration / dt)) + 1
    slices = split(plants, stages)

    def objective(trial):
        gains = sample(trial, config, fixed)
        candidate = with_gains(config, gains)
        bound = bound_breakdown(candidate).total
        excess = float(np.max(bound / limits - 1.0)) if limits is not None else -1.0
        record = {'trial': trial.number, 'gains': {k: v.tolist() for k, v in gains.items()},
                  'bound': bound.tolist(), 'feasible': excess <= 0}
        trial.set_user_attr('feasible', excess <= 0)
        if excess > 0:          # never simulated; below every feasible score (>= -1)
            record['value'] = -1.0 - excess
            log(record)
            return record['value']
        start = time.perf_counter()
        done = [[] for _ in draws]
        for stage, sl in enumerate(slices):
            for results, draw in zip(done, draws):
                results.append(simulate(candidate, take(*draw, sl), dt, steps, executor))
            upto = slice(0, sl.stop)
            each = [figures(candidate, take(*draw, upto), join(results), dt, duration)
                    for results, draw in zip(done, draws)]
            value = score(each, duration, sl.stop)
            record.update({'converged': min(f['converged'] for f in each),
                           'converged_each': [f['converged'] for f in each],
                           'p95': max((f['p95'] or duration) for f in each),
                           'nonfinite': sum(f['nonfinite'] for f in each),
                           'plants': sl.stop, 'value': value,
                           'wall_s': time.perf_counter() - start})
            trial.set_user_attr('converged', record['converged'])
            trial.set_user_attr('p95', record['p95'])
            trial.report(value, stage)
            if sl.stop < plants and trial.should_prune():
                record['pruned'] = True
                log(record)
                raise optuna.TrialPruned()
        log(record)
        return value

    # CMA-ES on the log-scaled gains: kp, kv, epsilon and the Gammas act together, and
    # CMA-ES learns their correlations (docs/tuning.md, "Why CMA-ES").  Pruned trials
    # are ranked by their last partial score, so the cheap bad ones still teach it.
    box = ranges(config, fixed or {})
    starts = [_flat(gains, box) for gains in start]
    with warnings.catch_warnings():
        # x0 is deprecated since Optuna 4.9 (to be removed in 6.0, requirements.txt pins 5.0)
        # and has no replacement for a start from a point: its warning is expected here.
        warnings.simplefilter('ignore', optuna.exceptions.ExperimentalWarning)
        warnings.simplefilter('ignore', FutureWarning)
        sampler = optuna.samplers.CmaEsSampler(seed=seed, consider_pruned_trials=True,
                                               warn_independent_sampling=False,
                                               x0=starts[0] if starts else None)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    pruner = optuna.pruners.PercentilePruner(KEEP_PERCENT, n_startup_trials=PRUNE_AFTER)
    study = optuna.create_study(direction='maximize', sampler=sampler, pruner=pruner)
    # Trial 0 is the input gains (clipped into the ranges), so they compete as a candidate.
    for flat in [_flat(gains_of(config), box)] + starts + [_flat(g, box) for g in candidates]:
        study.enqueue_trial(flat)
    study.optimize(objective, n_trials=trials, timeout=timeout,
                   callbacks=[progress] if progress else [])
    complete = [t for t in study.trials if t.user_attrs.get('feasible')
                and t.state == optuna.trial.TrialState.COMPLETE]
    if not complete:
        raise ConfigError('effort_limits', 'no candidate fits the limits; see `bound '
                          'PARAMS.yaml` for the part that breaks them')
    best = max(complete, key=lambda t: t.value)
    study.set_user_attr('best_feasible_trial', best.number)
    return _gains_from(best.params, config, fixed), study


def tuned_yaml(paths, gains, comments):
    """Return the text of the input files merged, with the gains replaced (ROS form)."""
    data = {}
    for path in paths:
        with open(path, encoding='utf-8') as stream:
            for key, body in (yaml.safe_load(stream) or {}).items():
                data.setdefault(key, {'ros__parameters': {}})['ros__parameters'].update(
                    body['ros__parameters'])
    section = next(k for k in data if k.lstrip('/') == 'regulator')
    params = data[section]['ros__parameters']
    for name, values in gains.items():
        values = [float(f'{v:.6g}') for v in np.ravel(values)]
        params[name] = values[0] if name == 'epsilon' else values
    head = ''.join(f'# {line}\n' for line in comments)
    return head + yaml.safe_dump(data, sort_keys=False, default_flow_style=None)


def _row(name, fig):
    return (f'| {name} | {fig["converged"]:.1%} | {fmt(fig["p50"])} | {fmt(fig["p95"])} | '
            f'{", ".join(f"{w:.3f}" for w in fig["worst_peak_over_bound"])} | '
            f'{fig["nonfinite"]} |')


def plot(path, before, after, history):
    """Write the settle-time distributions (held-out) and the search history."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    bins = np.linspace(0, max(1.0, np.nanmax(np.r_[before['settle'], after['settle'], 1.0])),
                       41)
    for name, figs in (('input gains', before), ('tuned', after)):
        times = figs['settle'][np.isfinite(figs['settle'])]
        axes[0].hist(times, bins=bins, alpha=0.6,
                     label=f'{name}: {figs["converged"]:.1%} settled')
    axes[0].set_xlabel('settle time to 1 mm [s] (held-out plants)')
    axes[0].set_ylabel('plants')
    axes[0].legend()
    done = [h for h in history if h['feasible'] and not h.get('pruned')]
    cut = [h for h in history if h.get('pruned')]
    axes[1].plot([h['trial'] for h in done], [h['converged'] for h in done], '.',
                 color='tab:blue', label='feasible trial, all plants')
    axes[1].plot([h['trial'] for h in cut], [h['converged'] for h in cut], '.', color='0.7',
                 label='pruned (settled fraction of the plants run)')
    bad = [h['trial'] for h in history if not h['feasible']]
    axes[1].plot(bad, np.zeros(len(bad)), 'x', color='tab:red', ms=4,
                 label='bound over the limits (not simulated)')
    value = [h['converged'] for h in done]
    axes[1].plot([h['trial'] for h in done], np.maximum.accumulate(value) if value else [],
                 '-', color='k', label='best so far')
    axes[1].set_xlabel('trial')
    axes[1].set_ylabel('settled fraction (search draw)')
    axes[1].legend(loc='lower right')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


CASES = {'on': (True,), 'off': (False,), 'both': (True, False)}     # --friction: drawn cases


def per_case(plants, cases):
    """Return the search plants of each friction case: --friction both splits them (rounded up)."""
    return -(-plants // len(cases))


def _kind(friction):
    return 'friction' if friction else 'friction-free'


def budget_parser(prog, description, plants, duration, trials,
                  plants_help='plants of the search draw'):
    """
    Return the parser of the options `tune` and `verdict` share.

    The YAML files, the budget (search and held-out plants, T, trials, seed) and where
    the plants run; ``check_budget`` rejects a budget below 1.
    """
    parser = argparse.ArgumentParser(prog=prog, description=description)
    parser.add_argument('params', nargs='+', help='parameter YAML (regulator: and sim:)')
    parser.add_argument('--plants', type=int, default=plants, help=plants_help)
    parser.add_argument('--holdout', type=int, default=1000,
                        help='plants of the held-out draw (per friction case)')
    parser.add_argument('--duration', type=float, default=duration, help='T [s]')
    parser.add_argument('--trials', type=int, default=trials, help='trials (per variant)')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--timeout', type=float, default=None, metavar='SECONDS',
                        help='end the search (per variant) after the trial running at '
                        'SECONDS of wall time, even before --trials; the trial count then '
                        'depends on the machine, so the same seed may give another result')
    parser.add_argument('--workers', type=int, default=None,
                        help='local worker processes (default: one per core)')
    parser.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                        help='run the plants on this Dask cluster instead of local workers')
    return parser


def check_budget(parser, args):
    """Exit with the parser's usage error for a budget below 1 or T <= the hold time."""
    if min(args.plants, args.holdout, args.trials) < 1 or args.duration <= montecarlo.HOLD \
            or (args.workers is not None and args.workers < 1) \
            or (args.timeout is not None and not args.timeout > 0):
        parser.error('--plants, --holdout, --trials, --workers must be >= 1, --duration > 1 s '
                     'and --timeout > 0')


def main(argv=None):
    """Command-line entry point; returns the process exit code."""
    parser = budget_parser('tune', __doc__.split('\n\n')[0], 500, 20.0, TRIALS,
                           'plants of the search draw; with --friction both, half of them '
                           '(rounded up) with friction and half without')
    parser.add_argument('--setpoint', type=float, nargs=2, default=montecarlo.SETPOINT,
                        help='x_d of the drawn two-link plants [m] (default: %(default)s; '
                        "a urdf arm keeps the YAML's)")
    parser.add_argument('--friction', choices=tuple(CASES), default='on',
                        help='plants drawn with friction (on), friction-free (off), or both: '
                        'one set for both, scored by the smaller settled fraction '
                        '(default: %(default)s)')
    parser.add_argument('--nominal', action='store_true',
                        help="tune for the YAML's own nominal scenario instead of the draw")
    parser.add_argument('--family', choices=tuple(families.FAMILIES), default='paper',
                        help='what the drawn two-link plants vary (docs/verdict.md; default: '
                        '%(default)s)')
    args = parser.parse_args(argv)
    check_budget(parser, args)
    try:
        paths = [find_config(p) for p in args.params]
        setup = load_scenario(*paths)
        config, est0, plant, q0, _, dt, *_ = setup
        urdf = setup.mass_scale is not None     # model: urdf, plants in PyBullet
        if not urdf and not isinstance(config.model, TwoLinkArm):
            raise ConfigError('model', "tune runs the 'two_link' arm (the Monte-Carlo plant) "
                              "and 'urdf' arms (docs/tuning.md)")
        if not urdf and (plant.friction_model != 'sign' or plant.gravity
                         or np.any(plant.viscous_friction)):
            raise ConfigError('friction_model', "the tuning plant is horizontal, with 'sign' "
                              'Coulomb friction only')
        if config.effort_limits is None:
            raise ConfigError('effort_limits', 'tune needs the limits the bound must fit')
        fam = families.FAMILIES[args.family]
        if urdf and args.family != 'paper':
            raise ConfigError('--family', 'families vary the two-link plants; a urdf arm '
                              "runs the 'paper' family only")
        if urdf:
            # The YAML's x_d; friction on is the sim section's, which may be none.
            args.setpoint, drawn = config.setpoint.tolist(), config
            has = bool(np.any(plant.coulomb_friction) or np.any(plant.viscous_friction))
            cases = tuple(dict.fromkeys(has and f for f in CASES[args.friction]))
            held_cases = cases      # a URDF plant costs about 2000 two-link plants
            bare = setup._replace(plant=replace(plant, coulomb_friction=np.zeros(plant.n),
                                                viscous_friction=np.zeros(plant.n)))

            def draw(count, seed, friction):
                return urdf_trials.draw(config, setup if friction else bare, count,
                                        np.random.default_rng(seed))
            nominal = urdf_trials.nominal_draw(config, setup)
        else:
            base = config.with_setpoint(args.setpoint)
            drawn = families.controller_config(base, fam, plant.link_lengths)
            cases, held_cases = CASES[args.friction], (True, False)

            def draw(count, seed, friction):
                return montecarlo.draw(base, plant.link_masses, count,
                                       np.random.default_rng(seed), friction, fam,
                                       plant.link_lengths)[:3]
            config = families.controller_config(config, fam, plant.link_lengths)
            nominal = nominal_draw(plant, est0, q0, fam, config.phi_j_box)
        search_draws = [draw(per_case(args.plants, cases), args.seed, f) for f in cases]
        held = {f: draw(args.holdout, args.seed + HELD_OUT_SEED_OFFSET, f) for f in held_cases}
    except ValueError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    folder = new_run_dir('tune')
    start = time.perf_counter()
    try:
        with pool(args.scheduler, args.workers) as executor:
            print(f'{args.trials} trials on {args.plants} plants x {args.duration:g} s '
                  f'({" + ".join(map(_kind, cases))}), on '
                  f'{args.scheduler or "local worker processes"}', file=sys.stderr, flush=True)
            with open(folder / 'trials.jsonl', 'w', encoding='utf-8') as trials_file:
                history = []

                def log(record):
                    history.append(record)
                    trials_file.write(json.dumps(record) + '\n')
                    trials_file.flush()

                target, target_draws = ((config, [nominal]) if args.nominal
                                        else (drawn, search_draws))
                gains, _ = search(target, target_draws, dt, args.duration, args.trials,
                                  args.seed, log, Progress(args.trials, timeout=args.timeout),
                                  executor, timeout=args.timeout)
            search_wall = time.perf_counter() - start
            tuned = with_gains(drawn, gains)
            main_case = cases[0]

            def run(cfg, drw):
                return evaluate(cfg, drw, dt, args.duration, executor)

            figs = {f'{name}_{_kind(f)}': run(cfg, held[f]) for f in held
                    for name, cfg in (('before', drawn), ('after', tuned))}
            figs['nominal_before'] = run(config, nominal)
            figs['nominal_after'] = run(with_gains(config, gains), nominal)
            for key, guess in (('static_zero', False), ('static_guess', True)):
                baseline = static(tuned, held[main_case], guess)
                figs[key] = None if baseline is None else run(*baseline)
    except ConfigError as err:
        print(f'error: {err}', file=sys.stderr)
        return 1
    wall = time.perf_counter() - start
    write_report(folder, args, argv, paths, config, drawn, tuned, gains, figs, history,
                 dt, (search_wall, wall), cases, 'gravity' if urdf else 'friction')
    return 0


def write_report(folder, args, argv, paths, config, drawn, tuned, gains, figs, history, dt,
                 walls, cases, estimate):
    """
    Write tune.md, tuned.yaml, tune.png and summary.json; print the head of tune.md.

    ``cases``: the friction cases searched; ``estimate``: what phi_hat holds.
    """
    search_wall, wall = walls
    before_b, after_b = bound_breakdown(drawn), bound_breakdown(tuned)
    main_kind = _kind(cases[0])
    kinds = [k for k in ('friction', 'friction-free') if f'after_{k}' in figs]
    after = figs[f'after_{main_kind}']
    kept = adaptation_kept(gains, {'gamma_dynamic': after['moved_phi'],
                                   'gamma_kinematic': after['moved_phi_j']})
    ran = len(history)
    cut = f' (--timeout {args.timeout:g} s ended it before {args.trials})' \
        if ran < args.trials else ''
    lines = [f'# tune: {" + ".join(args.params)}', '',
             f'{ran} trials{cut} on {args.plants} {" + ".join(map(_kind, cases))} plants '
             + (f'({per_case(args.plants, cases)} each) ' if len(cases) > 1 else '')
             + f'(seed {args.seed}), '
             f'T = {args.duration:g} s, dt = {dt:g} s; reported on {args.holdout} '
             f'held-out plants per case (seed {args.seed + HELD_OUT_SEED_OFFSET}); x_d = '
             f'{list(args.setpoint)}; search {search_wall:.0f} s, all {wall:.0f} s wall.' +
             (' Tuned for the nominal scenario (--nominal).' if args.nominal else ''), '',
             '| held-out plants | converged | settle p50 [s] | settle p95 [s] | '
             'worst peak / bound | non-finite |', '|---|---|---|---|---|---|']
    for kind in kinds:
        lines += [_row(f'input gains, {kind}', figs[f'before_{kind}']),
                  _row(f'tuned, {kind}', figs[f'after_{kind}'])]
    for key, name in (('static_zero', f'static Jacobian, tuned gains, {estimate} estimate 0'),
                      ('static_guess', f'static Jacobian, tuned gains, {estimate} estimate at '
                       'its initial guess')):
        name = f'{name}, {main_kind}'
        lines.append(_row(name, figs[key]) if figs[key] else f'| {name} | n/a (0 not in box) |')
    lines += ['', f'Nominal scenario of the YAML (x_d = {config.setpoint.tolist()}): settle time '
              f'{fmt(figs["nominal_before"]["p50"])} s with the input gains, '
              f'{fmt(figs["nominal_after"]["p50"])} s tuned (n/a: not settled within T).', '',
              '## Gains', '', '| gain | input | tuned |', '|---|---|---|']
    for name in GAINS:
        lines.append(f'| {name} | {[float(f"{v:.4g}") for v in gains_of(drawn)[name]]} | '
                     f'{[float(f"{v:.4g}") for v in np.ravel(gains[name])]} |')
    lines += ['', '## Adaptation the tuned set keeps', '']
    lines += [f'- {line}' for line in kept]
    lines += [f'- mean change of phi_hat over T on the held-out {main_kind} plants, per box '
              f'width: {np.round(after["moved_phi"], 4).tolist()}; of phi_J_hat: '
              f'{np.round(after["moved_phi_j"], 4).tolist()}']
    adapt, held_best = after['converged'], max(
        (figs[k]['converged'] for k in ('static_zero', 'static_guess') if figs[k]), default=0)
    lines.append(f'- adaptation {"earns" if adapt > held_best else "does not earn"} its place '
                 f'here: {adapt:.1%} settle adaptive, {held_best:.1%} with the best static '
                 f'Jacobian baseline ({main_kind}).')
    lines += ['', '## Bound against the limits (tuned)', ''] + after_b.table()
    lines += ['', f'Input gains: bound {np.round(before_b.total, 1).tolist()} N m; tuned: '
              f'{np.round(after_b.total, 1).tolist()} N m; limits '
              f'{config.effort_limits.tolist()} N m.', '', '![tune](tune.png)']
    if not families.FAMILIES[args.family].keeps_box:
        lines[3:3] = [f'No tuned.yaml: family {args.family} tunes a controller whose phi_J box '
                      "or layout is not the YAML's (docs/verdict.md); the gains are below and in "
                      'summary.json.', '']
    (folder / 'tune.md').write_text('\n'.join(lines) + '\n')
    comments = [f'tuned by `tune {" ".join(argv if argv is not None else sys.argv[1:])}`'] + [
        f'held-out {kind}: {figs[f"before_{kind}"]["converged"]:.1%} -> '
        f'{figs[f"after_{kind}"]["converged"]:.1%} settle to 1 mm within {args.duration:g} s'
        for kind in kinds] + [
        f'a-priori bound {np.round(after_b.total, 1).tolist()} N m <= effort_limits '
        f'{config.effort_limits.tolist()} N m', 'see tune.md beside this file']
    if families.FAMILIES[args.family].keeps_box:
        (folder / 'tuned.yaml').write_text(tuned_yaml(paths, gains, comments))
    plot(folder / 'tune.png', figs[f'before_{main_kind}'], after, history)
    summary = {key: {k: v for k, v in fig.items() if k != 'settle'} if fig else None
               for key, fig in figs.items()}
    summary.update({'gains': {k: np.ravel(v).tolist() for k, v in gains.items()},
                    'bound': after_b.total.tolist(), 'search_wall_s': search_wall,
                    'wall_s': wall, 'trials': ran, 'timeout_s': args.timeout,
                    'plants': args.plants,
                    'holdout': args.holdout, 'seed': args.seed, 'friction': args.friction,
                    'family': args.family,
                    'pruned': sum(bool(h.get('pruned')) for h in history)})
    (folder / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    print('\n'.join(lines[:12]))
    print(f'wrote {folder.resolve()}: tune.md, summary.json'
          + (', tuned.yaml' if (folder / 'tuned.yaml').exists() else ''), file=sys.stderr)


if __name__ == '__main__':
    sys.exit(main())
