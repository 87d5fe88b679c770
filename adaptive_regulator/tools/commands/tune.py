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
scenario family, batch/families.py), in the batch library's engines (adaptive_regulator/batch)
on local worker processes or a Dask cluster, in slices
after each of which a poor trial is pruned; the objective is the fraction
that settle to 1 mm within T (the
smaller over both friction cases with --friction both), then the p95 settle
time.  The best set is reported on held-out draws of another seed, beside
the input gains and the static-Jacobian baseline with the
tuned gains, and written to a run folder: tuned.yaml, tune.md, tune.png and
trials.jsonl.  Models: 'two_link' (the Monte-Carlo plant) and 'urdf', whose plants
are drawn from the mass and length boxes and run in PyBullet (batch/urdf_plants.py).
Exit status: 0, 1 for a failed run, 2 for a bad input.
"""

import argparse
from dataclasses import replace
import json
import sys
import time
from typing import NamedTuple

import numpy as np
import yaml

from ..lib.gain_search import (adaptation_kept, budget_parser, check_budget, evaluate, fmt,
                               GAINS, gains_of, HELD_OUT_SEED_OFFSET, Progress, search,
                               SearchSpec, static, TRIALS, with_gains)
from ..lib.progress import Bar, compile_note
from ..lib.runs import new_run_dir
from ..lib.scenario import find_config, load_scenario, load_sections
from ..lib.signals import stops_cleanly
from ...batch import families, two_link, urdf_plants
from ...batch.simulate import check_engine
from ...batch.workers import pool
from ...core.bounds import bound_breakdown
from ...core.errors import ConfigError
from ...nodes.arguments import finite_float
from ...params.files import scalar_value


def tuned_yaml(paths, gains, comments):
    """
    Return a parameter file with what the input files give each node, the gains replaced.

    The inputs are merged as the nodes merge them (tools/lib/scenario.py), so a later
    '/regulator' or '/**' section cannot override the tuned gains, and a string that
    rcl would read as another type (say 'y' or '1e-3') is written quoted.
    """
    data = {node: {name: value for name, value in values.items() if value is not None}
            for node, values in load_sections(*paths).items()}
    for name, values in gains.items():
        values = [float(f'{v:.6g}') for v in np.ravel(values)]
        data['regulator'][name] = values[0] if name == 'epsilon' else values
    head = ''.join(f'# {line}\n' for line in comments)
    body = {node: {'ros__parameters': values} for node, values in data.items()}
    return head + yaml.dump(body, Dumper=_RclDumper, sort_keys=False, default_flow_style=None)


class _RclDumper(yaml.SafeDumper):
    """PyYAML's safe dumper, quoting every string that rcl would not read as that string."""


_RclDumper.add_representer(str, lambda dumper, text: dumper.represent_scalar(
    'tag:yaml.org,2002:str', text,
    style=None if scalar_value(text) == ('string', text) else "'"))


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


class Budget(NamedTuple):
    """The default --plants and --trials of one kind of arm (docs/tuning.md)."""

    plants: int
    trials: int


# {urdf arm?: Budget}: a URDF plant-second costs about 40 two-link ones, so a URDF arm's
# search is sized to finish within 10 minutes on 2 cores (docs/tuning.md#urdf-arms).
BUDGETS = {False: Budget(500, TRIALS), True: Budget(64, 100)}


def per_case(plants, cases):
    """Return the search plants of each friction case: --friction both splits them (rounded up)."""
    return -(-plants // len(cases))


def _kind(friction):
    return 'friction' if friction else 'friction-free'


def parser():
    """Return the command's argument parser."""
    out = budget_parser('tune', __doc__.split('\n\n')[0], None, 20.0, None,
                        f'plants of the search draw (default: {BUDGETS[False].plants}; '
                        f'{BUDGETS[True].plants} for a urdf arm); with --friction both, half '
                        'of them (rounded up) with friction and half without',
                        f'trials (default: {BUDGETS[False].trials}; {BUDGETS[True].trials} '
                        'for a urdf arm)')
    out.add_argument('--setpoint', type=finite_float, nargs=2, default=two_link.SETPOINT,
                     help='x_d of the drawn two-link plants [m] (default: %(default)s; '
                     "a urdf arm keeps the YAML's)")
    out.add_argument('--friction', choices=tuple(CASES), default='on',
                     help='plants drawn with friction (on), friction-free (off), or both: '
                     'one set for both, scored by the smaller settled fraction '
                     '(default: %(default)s)')
    out.add_argument('--nominal', action='store_true',
                     help="tune for the YAML's own nominal scenario instead of the draw")
    out.add_argument('--family', choices=tuple(families.FAMILIES), default='paper',
                     help='what the drawn two-link plants vary (docs/verdict.md; default: '
                     '%(default)s)')
    return out


class Task(NamedTuple):
    """
    What one tune run searches and reports, built from the YAML and the options.

    ``config``: the YAML's controller (in the family's layout); ``drawn``: the
    controller of the drawn plants (the --setpoint's x_d for two-link plants);
    ``cases``: the friction cases searched, ``held``: {case: held-out Draw};
    ``search_draws``: one Draw per case; ``nominal``: the YAML's own scenario.
    """

    paths: list
    config: object
    drawn: object
    dt: float
    cases: tuple
    search_draws: list
    held: dict
    nominal: object
    estimate: str


def urdf_task(args, setup, paths):
    """
    Return the Task of a 'urdf' arm: plants in PyBullet, the YAML's x_d and friction.

    With an Fs box in the controller (friction_upper > 0), the friction plants draw
    their coulomb_friction in it (urdf_plants.draw); without, they have the sim's.
    """
    config, plant = setup.config, setup.plant
    if args.family != 'paper':
        raise ConfigError('--family', 'families vary the two-link plants; a urdf arm runs '
                          "the 'paper' family only")
    args.setpoint = config.setpoint.tolist()
    has = bool(np.any(plant.coulomb_friction) or np.any(plant.viscous_friction)
               or config.model.friction and np.any(urdf_plants.coulomb_box(config)[1]))
    cases = tuple(dict.fromkeys(has and f for f in CASES[args.friction]))
    bare = setup._replace(plant=replace(plant, coulomb_friction=np.zeros(plant.n),
                                        viscous_friction=np.zeros(plant.n)))

    def draw(count, seed, friction):
        return urdf_plants.draw(config, setup if friction else bare, count,
                                np.random.default_rng(seed), friction)
    # A URDF plant costs about 2000 two-link plants: held out on the searched cases only.
    return Task(paths, config, config, setup.dt, cases,
                [draw(per_case(args.plants, cases), args.seed, f) for f in cases],
                {f: draw(args.holdout, args.seed + HELD_OUT_SEED_OFFSET, f) for f in cases},
                urdf_plants.nominal_draw(config, setup),
                'gravity and friction' if config.model.friction else 'gravity')


def two_link_task(args, setup, paths):
    """Return the Task of the two-link arm: plants of the family, x_d of --setpoint."""
    plant, fam = setup.plant, families.FAMILIES[args.family]
    two_link.check_plant(setup.config, plant)
    base = setup.config.with_setpoint(args.setpoint)
    drawn = families.controller_config(base, fam, plant.link_lengths)
    config = families.controller_config(setup.config, fam, plant.link_lengths)
    cases = CASES[args.friction]

    def draw(count, seed, friction):
        return two_link.draw(base, plant.link_masses, count, np.random.default_rng(seed),
                             friction, fam, plant.link_lengths)[0]
    return Task(paths, config, drawn, setup.dt, cases,
                [draw(per_case(args.plants, cases), args.seed, f) for f in cases],
                {f: draw(args.holdout, args.seed + HELD_OUT_SEED_OFFSET, f)
                 for f in (True, False)},
                two_link.nominal_draw(plant, setup.estimates, setup.q0, fam,
                                      config.phi_j_box), 'friction')


def build(args):
    """Return the Task of the command line; ConfigError on a bad input."""
    paths = [find_config(p) for p in args.params]
    setup = load_scenario(*paths)
    if setup.config.effort_limits is None:
        raise ConfigError('effort_limits', 'tune needs the limits the bound must fit: set '
                          "effort_limits in the regulator's section")
    urdf = setup.mass_scale is not None
    args.plants = BUDGETS[urdf].plants if args.plants is None else args.plants
    args.trials = BUDGETS[urdf].trials if args.trials is None else args.trials
    return (urdf_task if urdf else two_link_task)(args, setup, paths)


def held_out(task, gains, duration, executor):
    """Return the figures of the input and tuned gains on every held-out and nominal draw."""
    tuned = with_gains(task.drawn, gains)
    runs = {f'{name}_{_kind(f)}': (cfg, task.held[f]) for f in task.held
            for name, cfg in (('before', task.drawn), ('after', tuned))}
    runs['nominal_before'] = (task.config, task.nominal)
    runs['nominal_after'] = (with_gains(task.config, gains), task.nominal)
    for key, guess in (('static_zero', False), ('static_guess', True)):
        runs[key] = static(tuned, task.held[task.cases[0]], guess)
    figs = {}
    with Bar(sum(len(r[1]) for r in runs.values() if r), 'held-out report', 'plant') as bar:
        for key, pair in runs.items():
            figs[key] = None if pair is None else evaluate(*pair, task.dt, duration, executor)
            bar.step(f'held-out report: {key} done', len(pair[1]) if pair else 0)
    return figs


def run_search(args, task, folder, executor):
    """Run the study, writing trials.jsonl as it goes; return (gains, history)."""
    print(f'{args.trials} trials on {args.plants} plants x {args.duration:g} s '
          f'({" + ".join(map(_kind, task.cases))}), on '
          f'{args.scheduler or "local worker processes"}', file=sys.stderr, flush=True)
    engines = {check_engine(None, draw.plants) for draw in task.search_draws}
    if engines & {'compiled', 'serial'}:
        print(compile_note('first trial'), file=sys.stderr, flush=True)
    if 'pybullet' in engines:
        print("note: the 'stiction' friction model runs in the pybullet engine, hundreds of "
              'times slower than the serial one: the time left shows after the first trial; '
              "to search faster, override the sim's friction_model with 'sign' "
              '(docs/tuning.md#what-a-urdf-search-costs)', file=sys.stderr, flush=True)
    history = []
    with open(folder / 'trials.jsonl', 'w', encoding='utf-8') as trials_file:
        def log(record):
            history.append(record)
            trials_file.write(json.dumps(record) + '\n')
            trials_file.flush()
        target, draws = ((task.config, [task.nominal]) if args.nominal
                         else (task.drawn, task.search_draws))
        spec = SearchSpec(target, draws, task.dt, args.duration, args.trials, args.seed,
                          timeout=args.timeout)
        gains, _ = search(spec, log, Progress(args.trials, timeout=args.timeout), executor)
    return gains, history


@stops_cleanly
def main(argv=None):
    """Command-line entry point; returns 0, 1 for a failed run, 2 for a bad input."""
    args = parser().parse_args(argv)
    check_budget(parser(), args)
    try:
        task = build(args)
    except ConfigError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    try:
        with pool(args.scheduler, args.workers) as executor:
            folder, start = new_run_dir('tune'), time.perf_counter()
            gains, history = run_search(args, task, folder, executor)
            search_wall = time.perf_counter() - start
            figs = held_out(task, gains, args.duration, executor)
    except ConfigError as err:      # no candidate fits the limits, or no scheduler
        print(f'error: {err}', file=sys.stderr)
        return 1
    write_report(Report(folder, args, argv, task, gains, figs, history,
                        (search_wall, time.perf_counter() - start)))
    return 0


class Report(NamedTuple):
    """What write_report writes: the run folder, the options, the Task and what came out."""

    folder: object
    args: argparse.Namespace
    argv: list
    task: Task
    gains: dict
    figs: dict
    history: list
    walls: tuple        # (search, all) [s]


def write_report(report):
    """Write tune.md, tuned.yaml, tune.png and summary.json; print the head of tune.md."""
    folder, args, argv, task, gains, figs, history = report[:7]
    tuned = with_gains(task.drawn, gains)
    search_wall, wall = report.walls
    lines = _summary_lines(report, tuned)
    (folder / 'tune.md').write_text('\n'.join(lines) + '\n')
    after_b = bound_breakdown(tuned)
    kinds = [k for k in ('friction', 'friction-free') if f'after_{k}' in figs]
    main_kind = _kind(task.cases[0])
    comments = [f'tuned by `tune {" ".join(argv if argv is not None else sys.argv[1:])}`'] + [
        f'held-out {kind}: {figs[f"before_{kind}"]["converged"]:.1%} -> '
        f'{figs[f"after_{kind}"]["converged"]:.1%} settle to 1 mm within {args.duration:g} s'
        for kind in kinds] + [
        f'a-priori bound {np.round(after_b.total, 1).tolist()} N m <= effort_limits '
        f'{task.config.effort_limits.tolist()} N m', 'see tune.md beside this file']
    family = families.FAMILIES[args.family]
    if family.keeps_box:
        written = dict(gains)
        if not (family.setpoints or args.nominal):    # the x_d the gains were tuned for
            written['setpoint'] = task.drawn.setpoint
            comments.insert(1, f"setpoint: the search's x_d {task.drawn.setpoint.tolist()} m")
        (folder / 'tuned.yaml').write_text(tuned_yaml(task.paths, written, comments))
    plot(folder / 'tune.png', figs[f'before_{main_kind}'], figs[f'after_{main_kind}'], history)
    summary = {key: {k: v for k, v in fig.items() if k != 'settle'} if fig else None
               for key, fig in figs.items()}
    summary.update({'gains': {k: np.ravel(v).tolist() for k, v in gains.items()},
                    'bound': after_b.total.tolist(), 'search_wall_s': search_wall,
                    'wall_s': wall, 'trials': len(history), 'timeout_s': args.timeout,
                    'plants': args.plants,
                    'holdout': args.holdout, 'seed': args.seed, 'friction': args.friction,
                    'family': args.family,
                    'pruned': sum(bool(h.get('pruned')) for h in history)})
    (folder / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    print('\n'.join(lines[:12]))
    print(f'wrote {folder.resolve()}: tune.md, summary.json'
          + (', tuned.yaml' if (folder / 'tuned.yaml').exists() else ''), file=sys.stderr)


def _summary_lines(report, tuned):
    """Return the lines of tune.md."""
    args, task, gains, figs, history = report[1], report.task, report.gains, report.figs, \
        report.history
    config, drawn, dt, cases, estimate = task.config, task.drawn, task.dt, task.cases, \
        task.estimate
    search_wall, wall = report.walls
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
    return lines


if __name__ == '__main__':
    sys.exit(main())
