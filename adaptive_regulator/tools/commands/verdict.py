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
Where adaptation earns its place: each adaptation on and off, tuned alike, on paired plants.

    verdict PARAMS.yaml [MORE.yaml ...] [--family NAME ...] [--plants N] [--holdout N]
        [--trials K] [--duration T] [--seed S] [--setpoint X Y] [--friction on|off]
        [--candidates SUMMARY.json] [--workers N | --scheduler tcp://HOST:PORT]

For each scenario family (batch/families.py) five variants of the law are
tuned by `tune`'s search (tools/lib/gain_search.py) under the same effort limits and the
same budget, on the same drawn plants: 'static' (Gamma0 = Gamma1 = 0: the
static Jacobian), 'friction_off' (Gamma0 = 0), 'kinematic_off' (Gamma1 = 0),
'full' (both searched), and 'full_warm' (both searched, CMA-ES started from
the tuned 'kinematic_off' gains).  An estimate whose Gamma is 0 never moves,
so its part of the a-priori bound uses the estimates it holds, not the box
(``held``).  All five then run on the same held-out plants; the report gives
each one's converged fraction, settle p50 / p95 and peak / bound, and for each
pair the exact McNemar test on the plants that converge under one but not the
other (docs/verdict.md).  The full set is also run with Gamma0 and with Gamma1
at 0, its other gains kept: what the adaptation itself adds to it.
``--candidates`` adds the tuned gains of an earlier
run's summary.json (same variant, same phi_J layout, every family) as the first
trials of each search, so that a search that misses a region another family's
search found does not decide the verdict.  The verdict lines set the full
adaptation ('full' or 'full_warm', the higher on the search draw) against each
variant without one.  Written to a run folder: verdict.md, a plot per family
(verdict_FAMILY.png), summary.json and trials.jsonl.
"""

from dataclasses import dataclass, replace
import json
import pathlib
import sys
import time

import numpy as np
from scipy.stats import binomtest

from ..lib import gain_search
from ..lib.progress import Bar, compile_note
from ..lib.runs import new_run_dir
from ..lib.scenario import find_config, load_scenario
from ..lib.signals import stops_cleanly
from ...batch import convergence, families, two_link
from ...batch.workers import pool
from ...core.bounds import bound_breakdown
from ...core.errors import ConfigError
from ...core.regulator import Box, Estimates
from ...nodes.arguments import finite_float

ALPHA = 0.05            # the level at which a paired difference is called significant


@dataclass(frozen=True)
class Variant:
    """One law to tune: which adaptations it keeps, and whose tuned gains start its search."""

    name: str
    description: str
    dynamic: bool
    kinematic: bool
    start: str = None


VARIANTS = (
    Variant('static', 'static Jacobian (Gamma0 = Gamma1 = 0)', False, False),
    Variant('friction_off', 'friction adaptation off (Gamma0 = 0)', False, True),
    Variant('kinematic_off', 'kinematic adaptation off (Gamma1 = 0)', True, False),
    Variant('full', 'full adaptation, same budget', True, True),
    Variant('full_warm', "full adaptation, search started from kinematic_off's gains",
            True, True, 'kinematic_off'),
)
# The verdict lines: (question, the variant without that adaptation, the estimate it
# adapts), each against the full adaptation: 'full' or 'full_warm', whichever scored
# higher on the search draw.
QUESTIONS = (('kinematic adaptation', 'kinematic_off', 'moved_phi_j'),
             ('friction adaptation', 'friction_off', 'moved_phi'),
             ('adaptation at all', 'static', None))
# Below this mean change over T, as a share of its box, an estimate is in effect held
# (gain_search.adaptation_kept's rule): a difference then comes from the set's other gains.
MOVED = 0.01


def held(config, variant, estimates):
    """
    Return ``config`` for ``variant``: Gamma 0 for each adaptation it drops.

    Such an estimate stays where it starts, so its box shrinks to the span of
    the initial ``estimates`` (every plant the variant will run): the bound's
    part from it (core/bounds.py, abs_max of the box) is that of the fixed
    estimates, and the clip of eq. (16) never acts.
    """
    if not variant.dynamic:
        config = replace(config, gamma_dynamic=np.zeros(config.model.p),
                         phi_box=Box(estimates.phi_hat.min(0), estimates.phi_hat.max(0)))
    if not variant.kinematic:
        config = replace(config, gamma_kinematic=np.zeros(config.model.p2),
                         phi_j_box=Box(estimates.phi_j_hat.min(0), estimates.phi_j_hat.max(0)))
    return config


def fixed_gains(variant, config):
    """Return the gains ``gain_search.search`` must not search for ``variant`` ({name: zeros})."""
    out = {}
    if not variant.dynamic:
        out['gamma_dynamic'] = np.zeros(config.model.p)
    if not variant.kinematic:
        out['gamma_kinematic'] = np.zeros(config.model.p2)
    return out


def starting_gains(gains):
    """Return ``gains`` with a Gamma of 0 raised to the lower end of tune's range (off)."""
    out = dict(gains)
    for name in ('gamma_dynamic', 'gamma_kinematic'):
        out[name] = np.maximum(np.asarray(gains[name], float), gain_search.RANGES[name][0])
    return out


def mcnemar(converged_a, converged_b):
    """
    Return the exact McNemar test of two paired outcomes (bool arrays over the same plants).

    (only_a, only_b, p): plants that converge under a but not b, the reverse, and the
    two-sided p-value of only_a against Binomial(only_a + only_b, 1/2) (1 when both are 0).
    """
    a, b = np.asarray(converged_a, bool), np.asarray(converged_b, bool)
    only_a, only_b = int(np.sum(a & ~b)), int(np.sum(~a & b))
    if only_a + only_b == 0:
        return only_a, only_b, 1.0
    return only_a, only_b, float(binomtest(only_a, only_a + only_b, 0.5).pvalue)


def converged_plants(fig, duration):
    """Return the per-plant converged mask of batch.figures' ``fig`` (NaN settle: never)."""
    return convergence.converged(fig['settle'], np.isfinite(fig['settle']), duration)


def verdict_line(question, gained, test, moved=None):
    """
    Return one sentence: does ``question`` (an adaptation) help, harm, or make no difference.

    ``moved``: the largest mean change of the adapted estimate over T under the full
    set, per box width; below MOVED the adaptation is in effect off in that set, so a
    difference is the other gains' and not the adaptation's.
    """
    only_a, only_b, p = test
    if p >= ALPHA:
        word = 'no significant difference'
    else:
        word = 'helps' if only_a > only_b else 'harms'
    line = (f'{question}: {word} ({gained:+.1%} converged; {only_a} plants converge only '
            f'with it, {only_b} only without; McNemar p = {p:.3g})')
    if moved is not None and moved < MOVED and p < ALPHA:
        line += (f'; but its estimates move at most {moved:.1%} of their box over T, so the '
                 'adaptation is in effect off and the difference comes from the other gains')
    return line


def earlier_gains(summary, variant, config):
    """Return the gains of ``variant`` in an earlier run's ``summary`` that fit ``config``."""
    sizes = gain_search.gain_sizes(config)
    found = [r[variant.name]['gains'] for r in (summary or {}).get('families', {}).values()
             if 'gains' in r.get(variant.name, {})]
    return [starting_gains({k: np.asarray(v, float) for k, v in g.items()})
            for g in found if all(len(g[k]) == n for k, n in sizes.items())]


def run_family(fam, setup, args, executor, log, earlier=None):
    """
    Tune the five variants on one family and run them on its held-out plants.

    ``earlier``: the summary.json of an earlier run, whose gains are tried first.
    """
    config, plant, dt = setup.config, setup.plant, setup.dt
    base = config.with_setpoint(args.setpoint)
    drawn = families.controller_config(base, fam, plant.link_lengths)
    friction = args.friction == 'on'

    def draw(count, seed):
        return two_link.draw(base, plant.link_masses, count, np.random.default_rng(seed),
                             friction, fam, plant.link_lengths)[0]

    search_draw = draw(args.plants, args.seed)
    held_draw = draw(args.holdout, args.seed + gain_search.HELD_OUT_SEED_OFFSET)
    every = Estimates(np.concatenate([search_draw.estimates.phi_hat,
                                      held_draw.estimates.phi_hat]),
                      np.concatenate([search_draw.estimates.phi_j_hat,
                                      held_draw.estimates.phi_j_hat]))
    results = {}
    for k, variant in enumerate(VARIANTS):
        print(f'{fam.name}: variant {k + 1}/{len(VARIANTS)}, {variant.name} '
              f'({variant.description})', file=sys.stderr, flush=True)
        cfg = held(drawn, variant, every)
        start = [starting_gains(results[variant.start]['gains'])] if variant.start else []
        began = time.perf_counter()

        def record(entry, name=variant.name):
            log({'family': fam.name, 'variant': name, **entry})

        try:
            spec = gain_search.SearchSpec(
                cfg, [search_draw], dt, args.duration, args.trials, args.seed,
                fixed=fixed_gains(variant, cfg), start=start,
                candidates=earlier_gains(earlier, variant, cfg), timeout=args.timeout)
            gains, study = gain_search.search(spec, record, gain_search.Progress(
                args.trials, args.timeout, f'{fam.name} {variant.name}'), executor)
        except ConfigError as err:      # no candidate fits the limits
            print(f'{fam.name}: {variant.name}: {err}', file=sys.stderr, flush=True)
            results[variant.name] = {'gains': None, 'error': str(err)}
            continue
        tuned = gain_search.with_gains(cfg, gains)
        fig = held_out(fam.name, variant.name, tuned, held_draw, dt, args.duration, executor)
        results[variant.name] = {'gains': gains, 'fig': fig, 'search_value': study.trials[
                                     study.user_attrs['best_feasible_trial']].value,
                                 'bound': bound_breakdown(tuned).total,
                                 'converged': converged_plants(fig, args.duration),
                                 'wall_s': time.perf_counter() - began}
    results['ablations'] = ablations(results, drawn, every, held_draw, dt, args.duration,
                                     executor)
    return results


def ablations(results, drawn, every, held_draw, dt, duration, executor):
    """
    Return {variant name: converged mask} of the full set with that variant's Gamma set to 0.

    The same gains otherwise, the held bound, the same held-out plants: what the adaptation
    itself adds to the set that won, apart from the other gains its search found.
    """
    full = full_choice(results)
    if full is None:
        return {}
    out = {}
    for variant in VARIANTS[1:3]:           # friction_off, kinematic_off
        cfg = held(drawn, variant, every)
        gains = dict(results[full]['gains'], **fixed_gains(variant, cfg))
        fig = held_out('ablation', f'{full} without {variant.name}',
                       gain_search.with_gains(cfg, gains),
                       held_draw, dt, duration, executor)
        out[variant.name] = converged_plants(fig, duration)
    return out


def held_out(family, what, config, draw, dt, duration, executor):
    """Return gain_search.evaluate of ``config`` on the held-out ``draw``, shown as a phase."""
    with Bar(len(draw), f'{family} {what}: held-out', 'plant') as bar:
        fig = gain_search.evaluate(config, draw, dt, duration, executor)
        bar.step(f'{family}: {what}: held-out plants done', len(draw))
    return fig


def full_choice(results):
    """Return 'full' or 'full_warm': the one with the higher score on the search draw."""
    scored = [n for n in ('full', 'full_warm') if results[n].get('gains') is not None]
    return max(scored, key=lambda n: results[n]['search_value'], default=None)


def pair_tests(results):
    """Return [(a, b, mcnemar(a, b))] for every pair of variants that found gains."""
    names = [v.name for v in VARIANTS if results[v.name].get('gains') is not None]
    return [(a, b, mcnemar(results[a]['converged'], results[b]['converged']))
            for i, a in enumerate(names) for b in names[i + 1:]]


def family_markdown(fam, results, args, limits):
    """Return the Markdown section of one family."""
    lines = [f'## {fam.name}: {fam.description}', '',
             '| variant | converged | settle p50 [s] | settle p95 [s] | worst peak / bound | '
             'a-priori bound [N m] | non-finite | tuning wall [s] |',
             '|---|---|---|---|---|---|---|---|']
    for v in VARIANTS:
        r = results[v.name]
        if r.get('gains') is None:
            lines.append(f'| {v.name} | no gains fit the limits {limits} | | | | | | |')
            continue
        f = r['fig']
        lines.append(f'| {v.name} | {f["converged"]:.1%} | {gain_search.fmt(f["p50"])} | '
                     f'{gain_search.fmt(f["p95"])} | '
                     f'{", ".join(f"{w:.3f}" for w in f["worst_peak_over_bound"])} | '
                     f'{", ".join(f"{b:.1f}" for b in r["bound"])} | {f["nonfinite"]} | '
                     f'{r["wall_s"]:.0f} |')
    tests = pair_tests(results)
    lines += ['', '| pair (a vs b) | converge only under a | only under b | McNemar p |',
              '|---|---|---|---|']
    lines += [f'| {a} vs {b} | {t[0]} | {t[1]} | {t[2]:.3g} |' for a, b, t in tests]
    lines += ['']
    found = {(a, b): t for a, b, t in tests}
    found.update({(b, a): (t[1], t[0], t[2]) for a, b, t in tests})     # the same test, turned
    with_it = full_choice(results)
    for question, without, estimate in QUESTIONS:
        if (with_it, without) in found:
            fig = results[with_it]['fig']
            gained = fig['converged'] - results[without]['fig']['converged']
            moved = max(fig[estimate]) if estimate else None
            lines.append(f'- {with_it} against {without}: '
                         f'{verdict_line(question, gained, found[(with_it, without)], moved)}')
        if without in results['ablations']:     # the same set, that Gamma at 0
            held_set, conv = results['ablations'][without], results[with_it]['converged']
            line = verdict_line(question, conv.mean() - held_set.mean(), mcnemar(conv, held_set))
            lines.append(f"- {with_it} against its own gains with {without}'s Gamma at 0: "
                         f'{line}')
    lines += ['', '| variant | kp | kv | epsilon | Gamma0 | Gamma1 |', '|---|---|---|---|---|---|']
    for v in VARIANTS:
        gains = results[v.name].get('gains')
        if gains is not None:
            lines.append(f'| {v.name} | ' + ' | '.join(
                ', '.join(f'{x:.3g}' for x in np.ravel(gains[k]))
                for k in gain_search.GAINS) + ' |')
    return lines + ['', f'![{fam.name}](verdict_{fam.name}.png)', '']


def plot(path, fam, results, duration):
    """Write the converged fraction (95 % interval) and the settle-time CDF of each variant."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, (bars, cdf) = plt.subplots(1, 2, figsize=(11, 4))
    names = [v.name for v in VARIANTS if results[v.name].get('gains') is not None]
    for i, name in enumerate(names):
        conv = results[name]['converged']
        ci = binomtest(int(conv.sum()), len(conv)).proportion_ci()
        share = conv.mean()
        bars.bar(i, share, color=f'C{i}')
        bars.errorbar(i, share, [[share - ci.low], [ci.high - share]], color='k', capsize=4)
        times = np.sort(results[name]['fig']['settle'][conv])
        cdf.step(np.concatenate([[0.0], times]), np.arange(len(times) + 1) / len(conv),
                 where='post', color=f'C{i}', label=name)
    bars.set_xticks(range(len(names)), names, rotation=20)
    bars.set_ylabel('converged to 1 mm (95 % interval)')
    bars.set_ylim(0, 1)
    cdf.set_xlim(0, duration)
    cdf.set_xlabel('settle time [s]')
    cdf.set_ylabel('share of held-out plants settled')
    cdf.legend(fontsize='small')
    fig.suptitle(f'{fam.name}: {fam.description}')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def summary_of(results):
    """Return the JSON-ready results of one family."""
    out = {}
    for name in (v.name for v in VARIANTS):
        r = results[name]
        if r.get('gains') is None:
            out[name] = {'error': r['error']}
            continue
        out[name] = {'gains': {k: np.ravel(v).tolist() for k, v in r['gains'].items()},
                     'bound': r['bound'].tolist(), 'wall_s': r['wall_s'],
                     'search_value': r['search_value'],
                     **{k: v for k, v in r['fig'].items() if k != 'settle'}}
    full = out['verdict_full'] = full_choice(results)
    out['ablations'] = {name: {'converged': float(held_set.mean()),
                               'mcnemar': mcnemar(results[full]['converged'], held_set)}
                        for name, held_set in results['ablations'].items()}
    out['mcnemar'] = [{'a': a, 'b': b, 'only_a': t[0], 'only_b': t[1], 'p': t[2]}
                      for a, b, t in pair_tests(results)]
    return out


def parser():
    """Return the command's argument parser."""
    out = gain_search.budget_parser('verdict', __doc__.split('\n\n')[0], 250, 30.0, 100)
    out.add_argument('--family', nargs='+', choices=tuple(families.FAMILIES),
                     default=['paper'], help='scenario families (default: %(default)s)')
    out.add_argument('--setpoint', type=finite_float, nargs=2, default=two_link.SETPOINT,
                     help='x_d [m] of the families with a fixed one (default: %(default)s)')
    out.add_argument('--friction', choices=('on', 'off'), default='on',
                     help='plants drawn with friction, or friction-free (default: %(default)s)')
    out.add_argument('--candidates', default=None, metavar='SUMMARY.json',
                     help="an earlier verdict run's summary.json: its tuned gains are tried "
                     'first in each search')
    return out


def build(args):
    """Return (setup, earlier summary or None) of the command line; ConfigError on bad input."""
    earlier = None
    if args.candidates:
        try:
            earlier = json.loads(pathlib.Path(args.candidates).read_text())
        except (OSError, ValueError) as err:
            raise ConfigError('--candidates', f'cannot read {args.candidates}: {err}; give '
                              'the summary.json of an earlier verdict run') from None
    setup = load_scenario(*[find_config(p) for p in args.params])
    two_link.check_plant(setup.config, setup.plant)
    if setup.config.effort_limits is None:
        raise ConfigError('effort_limits', 'verdict needs the limits every variant must fit: '
                          "set effort_limits in the regulator's section")
    return setup, earlier


@stops_cleanly
def main(argv=None):
    """Command-line entry point; returns 0, or 2 for a bad input."""
    args = parser().parse_args(argv)
    gain_search.check_budget(parser(), args)
    try:
        setup, earlier = build(args)
    except ConfigError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    config = setup.config
    folder = new_run_dir('verdict')
    start = time.perf_counter()
    limits = config.effort_limits.tolist()
    lines = [f'# verdict: {" + ".join(args.params)}', '',
             f'Each variant: {args.trials} trials on {args.plants} '
             f'{"friction" if args.friction == "on" else "friction-free"} plants (seed '
             f'{args.seed}), T = {args.duration:g} s, effort limits {limits} N m; reported on '
             f'{args.holdout} held-out plants '
             f'(seed {args.seed + gain_search.HELD_OUT_SEED_OFFSET}), '
             'the same for every variant.', '']
    summary = {'args': vars(args), 'families': {}}
    print(compile_note('first trial'), file=sys.stderr, flush=True)
    with pool(args.scheduler, args.workers) as executor, \
            open(folder / 'trials.jsonl', 'w', encoding='utf-8') as trials_file:
        def log(entry):
            trials_file.write(json.dumps(entry) + '\n')
            trials_file.flush()

        for fam in (families.FAMILIES[name] for name in args.family):
            results = run_family(fam, setup, args, executor, log, earlier)
            lines += family_markdown(fam, results, args, limits)
            plot(folder / f'verdict_{fam.name}.png', fam, results, args.duration)
            summary['families'][fam.name] = summary_of(results)
            (folder / 'verdict.md').write_text('\n'.join(lines) + '\n')     # after each family
    summary['wall_s'] = time.perf_counter() - start
    lines.insert(3, f'Wall time {summary["wall_s"]:.0f} s.')
    (folder / 'verdict.md').write_text('\n'.join(lines) + '\n')
    (folder / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    print('\n'.join(lines))
    print(f'wrote {folder.resolve()}: verdict.md, verdict_*.png, summary.json, trials.jsonl',
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
