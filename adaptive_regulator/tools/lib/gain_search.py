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
The gain search that `tune` and `verdict` share: the space, the objective, the study.

Optuna's CMA-ES sampler (seeded: same seed, same result) searches kp per task
axis, kv per joint, epsilon, Gamma0 and Gamma1 per entry, all on log scales
(docs/tuning.md).  A candidate whose a-priori bound (core/bounds.py) exceeds
effort_limits is never simulated: it scores below every feasible one, by its
excess.  The others run their plants (batch.simulate) in slices after each of
which a poor trial is pruned; the objective is the smallest settled fraction
over the draws, then the p95 settle time.
"""

from dataclasses import dataclass, replace
import time
import warnings

import numpy as np
import optuna

from .progress import Bar
from ...batch.convergence import HOLD, steps_of
from ...batch.draws import BatchResult
from ...batch.figures import figures
from ...batch.simulate import simulate
from ...batch.workers import split
from ...core.bounds import bound_breakdown
from ...core.errors import ConfigError
from ...core.regulator import Estimates
from ...nodes.arguments import non_negative_int, Parser, positive_float, positive_int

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
    """
    Return (config, draw) of the static-Jacobian baseline: Gamma0 = Gamma1 = 0 (held).

    phi_hat held at its initial guess, or at 0 (None when 0 is outside the phi box).
    """
    est = draw.estimates
    phi = est.phi_hat if friction_guess else np.zeros_like(est.phi_hat)
    if not friction_guess and not config.phi_box.contains(np.zeros(config.model.p)):
        return None
    held = replace(config, gamma_dynamic=np.zeros(config.model.p),
                   gamma_kinematic=np.zeros(config.model.p2))
    return held, draw.with_estimates(Estimates(phi, est.phi_j_hat))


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
    """
    A bar over the trials with the best so far (progress.Bar); without a terminal a line each.

    The line: trials done (pruned), best so far, time left.
    """

    def __init__(self, trials, timeout=None, desc='trials'):
        self.trials, self.timeout = trials, timeout
        self.start = time.perf_counter()
        self.bar = Bar(trials, desc, 'trial')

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
        self.bar.step(f'trial {done}/{self.trials} ({pruned} pruned): {text}; {elapsed:.0f} s '
                      f'elapsed, about {left:.0f} s left', status=f'{pruned} pruned, {text}')

    def close(self):
        """End the bar."""
        self.bar.close()


def fmt(value):
    """Return a figure to 2 decimals, or 'n/a' for None (never settled)."""
    return 'n/a' if value is None else f'{value:.2f}'


@dataclass(frozen=True)
class SearchSpec:
    """
    What one Optuna study searches: the controller, its draws and the budget.

    ``draws``: one Draw per friction case, all of one size.  ``fixed`` ({gain: values})
    are not searched (verdict switches an adaptation off with a Gamma of 0).
    ``start`` (gain sets) are tried first, after the input gains; CMA-ES's initial mean
    is the first of them (else the centre of the ranges).  ``candidates`` (gain sets)
    are tried next, without moving that mean.  ``timeout`` [s] ends the study after
    the trial running at that wall time (Optuna's ``optimize(timeout=)``).
    """

    config: object
    draws: list
    dt: float
    duration: float
    trials: int
    seed: int
    fixed: dict = None
    start: tuple = ()
    candidates: tuple = ()
    timeout: float = None
    stages: int = STAGES


def search(spec, log, progress=None, executor=None):
    """
    Run the Optuna study of ``spec`` (a SearchSpec); return (gains, study).

    ``log`` gets one dict per trial (trials.jsonl).  Infeasible candidates (bound over
    the limits) are scored below every feasible one, without simulation.  A feasible
    one runs its plants in ``spec.stages`` slices; after each, Optuna's PercentilePruner
    stops it if its score so far is below the best quarter of the earlier trials at that
    slice (docs/tuning.md, "Pruning").
    """
    box = ranges(spec.config, spec.fixed or {})
    starts = [_flat(gains, box) for gains in spec.start]
    study = optuna.create_study(direction='maximize', sampler=_sampler(spec.seed, starts),
                                pruner=optuna.pruners.PercentilePruner(
                                    KEEP_PERCENT, n_startup_trials=PRUNE_AFTER))
    # Trial 0 is the input gains (clipped into the ranges), so they compete as a candidate.
    for flat in ([_flat(gains_of(spec.config), box)] + starts
                 + [_flat(g, box) for g in spec.candidates]):
        study.enqueue_trial(flat)
    try:
        study.optimize(_objective(spec, log, executor), n_trials=spec.trials,
                       timeout=spec.timeout, callbacks=[progress] if progress else [])
    finally:
        if progress:
            progress.close()
    complete = [t for t in study.trials if t.user_attrs.get('feasible')
                and t.state == optuna.trial.TrialState.COMPLETE]
    if not complete:
        raise ConfigError('effort_limits', 'no candidate fits the limits; see `bound '
                          'PARAMS.yaml` for the part that breaks them')
    best = max(complete, key=lambda t: t.value)
    study.set_user_attr('best_feasible_trial', best.number)
    return _gains_from(best.params, spec.config, spec.fixed), study


def _sampler(seed, starts):
    """
    Return the seeded CMA-ES sampler on the log-scaled gains.

    kp, kv, epsilon and the Gammas act together, and CMA-ES learns their correlations
    (docs/tuning.md, "Why CMA-ES").  Pruned trials are ranked by their last partial
    score, so the cheap bad ones still teach it.
    """
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with warnings.catch_warnings():
        # x0 is deprecated since Optuna 4.9 (to be removed in 6.0, requirements.txt pins 5.0)
        # and has no replacement for a start from a point: its warning is expected here.
        warnings.simplefilter('ignore', optuna.exceptions.ExperimentalWarning)
        warnings.simplefilter('ignore', FutureWarning)
        return optuna.samplers.CmaEsSampler(seed=seed, consider_pruned_trials=True,
                                            warn_independent_sampling=False,
                                            x0=starts[0] if starts else None)


def _objective(spec, log, executor):
    """Return the study's objective: bound first, then the plants slice by slice."""
    config, draws, dt, duration = spec.config, spec.draws, spec.dt, spec.duration
    plants, limits = len(draws[0]), config.effort_limits
    steps = steps_of(duration, dt)
    slices = split(plants, spec.stages)

    def objective(trial):
        gains = sample(trial, config, spec.fixed)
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
                results.append(simulate(candidate, draw.take(sl), dt, steps,
                                        executor=executor))
            upto = slice(0, sl.stop)
            each = [figures(candidate, draw.take(upto), BatchResult.join(results), dt,
                            duration) for results, draw in zip(done, draws)]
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
    return objective


def evaluate(config, draw, dt, duration, executor=None):
    """Run the plants of ``draw`` for ``duration``; return batch.figures.figures of them."""
    result = simulate(config, draw, dt, steps_of(duration, dt), executor=executor)
    return figures(config, draw, result, dt, duration)


def budget_parser(prog, description, plants, duration, trials,
                  plants_help='plants of the search draw', trials_help='trials (per variant)'):
    """
    Return the parser of the options `tune` and `verdict` share.

    The YAML files, the budget (search and held-out plants, T, trials, seed) and where
    the plants run; the types refuse a count below 1, ``check_budget`` a T <= HOLD.
    """
    parser = Parser(prog=prog, description=description)
    parser.add_argument('params', nargs='+', help='parameter YAML (regulator: and sim:)')
    parser.add_argument('--plants', type=positive_int, default=plants, help=plants_help)
    parser.add_argument('--holdout', type=positive_int, default=1000,
                        help='plants of the held-out draw (per friction case)')
    parser.add_argument('--duration', type=positive_float, default=duration, help='T [s]')
    parser.add_argument('--trials', type=positive_int, default=trials, help=trials_help)
    parser.add_argument('--seed', type=non_negative_int, default=0)
    parser.add_argument('--timeout', type=positive_float, default=None, metavar='SECONDS',
                        help='end the search (per variant) after the trial running at '
                        'SECONDS of wall time, even before --trials; the trial count then '
                        'depends on the machine, so the same seed may give another result')
    parser.add_argument('--workers', type=positive_int, default=None,
                        help='local worker processes (default: one per core)')
    parser.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                        help='run the plants on this Dask cluster instead of local workers')
    return parser


def check_budget(parser, args):
    """Exit with the parser's one-line usage error for T <= HOLD (nothing settles in it)."""
    if args.duration <= HOLD:
        parser.error(f'argument --duration: expected more than the {HOLD:g} s a run must '
                     f'hold to settle, got {args.duration:g}')
