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

"""The `tune` command: the hard bound constraint, seeded reproducibility, its outputs."""

from dataclasses import replace
import json
import time

from adaptive_regulator.batch import compiled as engine, two_link
from adaptive_regulator.batch.draws import BatchResult
from adaptive_regulator.batch.simulate import simulate
from adaptive_regulator.tools.commands import tune
from adaptive_regulator.tools.lib import baselines, gain_search
from adaptive_regulator.tools.lib.gain_search import SearchSpec
from adaptive_regulator.tools.lib.scenario import load_scenario
import numpy as np
import pytest
import yaml

PAPER = 'config/paper_two_link.yaml'


@pytest.fixture(scope='module')
def paper():
    setup = load_scenario(PAPER)
    config = setup.config.with_setpoint(two_link.SETPOINT)
    draw, _ = two_link.draw(config, setup.plant.link_masses, 12, np.random.default_rng(8))
    engine.warm_up()
    return config, draw, setup.dt


def by_hand(gains):
    """Return the paper box's bound, written out: Fs <= 1, L1 <= 2, L2 <= 1 (test_bound)."""
    norm = np.hypot(*gains['kp'])
    return np.array([1 + 3 * norm + gains['kv'][0], 1 + norm + gains['kv'][1]])


def test_candidates_over_the_limits_are_never_simulated(paper, monkeypatch):
    config, draw, dt = paper
    simulated = []

    def counting(cfg, *args, **kwargs):
        simulated.append((cfg.kp.copy(), cfg.kv.copy()))
        return simulate(cfg, *args, **kwargs)

    monkeypatch.setattr(gain_search, 'simulate', counting)
    config = replace(config, effort_limits=np.array([200.0, 60.0]))     # the input gains: over
    records = []
    gain_search.search(SearchSpec(config, [draw], dt, 1.5, 12, 3), records.append)
    feasible = [r for r in records if r['feasible']]
    assert 0 < len(feasible) < len(records)
    assert {tuple(kp) for kp, _ in simulated} == {tuple(r['gains']['kp']) for r in feasible}
    for record in records:
        over = np.any(by_hand(record['gains']) > config.effort_limits)
        assert record['feasible'] == (not over)
    for kp, kv in simulated:
        assert np.all(by_hand({'kp': kp, 'kv': kv}) <= config.effort_limits)


def test_same_seed_same_result(paper):
    config, draw, dt = paper
    runs = []
    for _ in range(2):
        records = []
        gains, _ = gain_search.search(SearchSpec(config, [draw], dt, 1.5, 6, 11), records.append)
        runs.append((gains, [(r['gains'], r['value']) for r in records]))
    assert runs[0][1] == runs[1][1]
    for name in gain_search.GAINS:
        np.testing.assert_array_equal(runs[0][0][name], runs[1][0][name])
    other = []
    gain_search.search(SearchSpec(config, [draw], dt, 1.5, 6, 12), other.append)
    assert [r['gains'] for r in other] != [g for g, _ in runs[0][1]]


def test_score_ranks_one_more_plant_above_any_p95():
    settled_more = {'converged': 0.51, 'p95': 19.9}
    faster = {'converged': 0.50, 'p95': 0.1}
    assert gain_search.score([settled_more], 20.0, 100) > gain_search.score([faster], 20.0, 100)
    assert gain_search.score([{'converged': 0.5, 'p95': 3.0}], 20.0, 100) > gain_search.score(
        [faster | {'p95': 4.0}], 20.0, 100)


def test_score_of_two_draws_is_set_by_the_worse_one():
    good, bad = {'converged': 0.95, 'p95': 5.0}, {'converged': 0.40, 'p95': 5.0}
    even = {'converged': 0.60, 'p95': 5.0}
    assert gain_search.score([good, bad], 20.0, 100) < gain_search.score([even, even], 20.0, 100)
    assert gain_search.score([good, bad], 20.0, 100) == gain_search.score([bad, good], 20.0, 100)


def test_pruned_trials_stop_early_and_never_win(paper, monkeypatch):
    """A constructed engine: the share of plants that settle grows with kv[0]."""
    config, draw, dt = paper
    count = len(draw)

    def fake(cfg, part, dt, steps, executor=None):
        share = np.clip(np.log10(cfg.kv[0]) / 3 + 0.5, 0.0, 1.0)
        rank = (np.arange(len(part)) + 0.5) / len(part)
        last = np.where(rank < share, -1, steps - 1)       # settled at once, or never
        return BatchResult(np.zeros(len(part)), last, np.zeros((len(part), 2)),
                           np.ones(len(part), bool), part.estimates)

    monkeypatch.setattr(gain_search, 'simulate', fake)
    monkeypatch.setattr(gain_search, 'PRUNE_AFTER', 3)
    records = []
    gains, _ = gain_search.search(SearchSpec(config, [draw], dt, 1.5, 30, 5, stages=4),
                                  records.append)
    pruned = [r for r in records if r.get('pruned')]
    complete = [r for r in records if r['feasible'] and not r.get('pruned')]
    assert pruned and all(r['plants'] < count for r in pruned)
    assert all(r['plants'] == count for r in complete)
    best = max(complete, key=lambda r: r['value'])
    assert all(r['value'] <= best['value'] for r in pruned)
    np.testing.assert_allclose(gains['kv'], best['gains']['kv'])


def test_timeout_ends_the_search_after_the_running_trial(paper, monkeypatch):
    """A constructed engine that takes 0.05 s per slice: 100 trials would take 10 s."""
    config, draw, dt = paper

    def slow(cfg, part, dt, steps, executor=None):
        time.sleep(0.05)
        return BatchResult(np.zeros(len(part)), np.full(len(part), -1),
                           np.zeros((len(part), 2)), np.ones(len(part), bool), part.estimates)

    monkeypatch.setattr(gain_search, 'simulate', slow)
    records = []
    gain_search.search(SearchSpec(config, [draw], dt, 1.5, 100, 5, timeout=0.3, stages=2),
                       records.append)
    assert 1 <= len(records) < 100


def test_static_baseline_is_the_static_jacobian_controller(paper):
    config, draw, dt = paper
    held, held_draw = gain_search.static(config, draw, friction_guess=False)
    np.testing.assert_array_equal(held_draw.estimates.phi_hat, 0.0)
    steps = 801
    out = simulate(held, held_draw, dt, steps, 'compiled')
    ref = simulate(config, held_draw, dt, steps, 'numpy', controller=baselines.StaticJacobian)
    assert np.abs(out.final - ref.final).max() <= 1e-9
    np.testing.assert_array_equal(out.estimates.phi_j_hat, draw.estimates.phi_j_hat)   # held


def test_adaptation_at_the_lower_end_is_called_off():
    lines = gain_search.adaptation_kept({'gamma_dynamic': [30.0, 1e-4 * 3],
                                         'gamma_kinematic': [1e-9 * 2, 0.5]})
    assert 'kept' in lines[0] and 'adaptation off' in lines[1]
    assert 'adaptation off' in lines[2] and 'kept' in lines[3]
    moved = gain_search.adaptation_kept({'gamma_dynamic': [30.0], 'gamma_kinematic': [0.5]},
                                        {'gamma_dynamic': [0.3], 'gamma_kinematic': [0.002]})
    assert 'in effect off' not in moved[0] and moved[1].endswith('0.2% of its box over T: '
                                                                 'in effect off)')


def test_command_writes_the_run_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    limits = tmp_path / 'limits.yaml'
    limits.write_text(yaml.safe_dump({'regulator': {'ros__parameters': {
        'effort_limits': [450.0, 150.0]}}}))      # the input gains (trial 0) fit them
    assert tune.main([PAPER, str(limits), '--plants', '10', '--holdout', '10',
                      '--duration', '2', '--trials', '5']) == 0
    folder = next(p for p in tmp_path.iterdir() if p.is_dir())
    records = [json.loads(line) for line in (folder / 'trials.jsonl').read_text().splitlines()]
    assert [r['trial'] for r in records] == list(range(5))
    summary = json.loads((folder / 'summary.json').read_text())
    # tuned.yaml is a parameter file the tools read, with the tuned gains inside the limits.
    config = load_scenario(str(folder / 'tuned.yaml'))[0]
    np.testing.assert_allclose(config.kp, summary['gains']['kp'], rtol=1e-5)
    np.testing.assert_array_equal(config.effort_limits, [450.0, 150.0])
    # The x_d the plants were drawn with (--setpoint's default), not the YAML's own.
    np.testing.assert_array_equal(config.setpoint, two_link.SETPOINT)
    assert load_scenario(PAPER).config.setpoint.tolist() != list(two_link.SETPOINT)
    assert np.all(by_hand({'kp': config.kp, 'kv': config.kv}) <= [450.0, 150.0])
    best = max((r for r in records if r['feasible']), key=lambda r: r['value'])
    np.testing.assert_allclose(summary['gains']['kv'], best['gains']['kv'])
    text = (folder / 'tune.md').read_text()
    assert 'static Jacobian, tuned gains, friction estimate 0' in text
    assert '## Adaptation the tuned set keeps' in text
    assert (folder / 'tune.png').stat().st_size > 0
    assert 'trial 5/5' in capsys.readouterr().err


def test_both_friction_cases_split_the_plants(tmp_path, monkeypatch):
    """--friction both: half the plants with friction, half without, so a trial costs one case."""
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    limits = tmp_path / 'limits.yaml'
    limits.write_text(yaml.safe_dump({'regulator': {'ros__parameters': {
        'effort_limits': [450.0, 150.0]}}}))      # the input gains (trial 0) fit them
    assert tune.main([PAPER, str(limits), '--plants', '6', '--holdout', '4', '--duration', '2',
                      '--trials', '2', '--friction', 'both', '--workers', '1']) == 0
    folder = next(p for p in tmp_path.iterdir() if p.is_dir())
    first = json.loads((folder / 'trials.jsonl').read_text().splitlines()[0])
    assert first['plants'] == 3 and len(first['converged_each']) == 2
    assert '6 friction + friction-free plants (3 each)' in (folder / 'tune.md').read_text()


def test_a_family_whose_box_is_not_the_yamls_writes_no_tuned_yaml(tmp_path, monkeypatch):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    limits = tmp_path / 'limits.yaml'
    limits.write_text(yaml.safe_dump({'regulator': {'ros__parameters': {
        'effort_limits': [450.0, 150.0]}}}))
    assert tune.main([PAPER, str(limits), '--plants', '6', '--holdout', '6', '--duration', '2',
                      '--trials', '3', '--family', 'camera30', '--workers', '1']) == 0
    folder = next(p for p in tmp_path.iterdir() if p.is_dir())
    summary = json.loads((folder / 'summary.json').read_text())
    assert summary['family'] == 'camera30' and len(summary['gains']['gamma_kinematic']) == 4
    assert not (folder / 'tuned.yaml').exists()
    assert 'No tuned.yaml: family camera30' in (folder / 'tune.md').read_text()


def test_no_candidate_inside_the_limits_is_one_clear_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    limits = tmp_path / 'limits.yaml'
    limits.write_text(yaml.safe_dump({'regulator': {'ros__parameters': {
        'effort_limits': [1.5, 1.5]}}}))         # below the friction part (1 N m) + kv
    assert tune.main([PAPER, str(limits), '--plants', '4', '--holdout', '4',
                      '--duration', '2', '--trials', '3']) == 1
    assert 'error: effort_limits: no candidate fits the limits' in capsys.readouterr().err


@pytest.mark.parametrize('path, plants, trials', [(PAPER, 500, 500),
                                                  ('config/kuka_iiwa.yaml', 64, 100)])
def test_the_default_budget_is_the_arms(path, plants, trials):
    """A URDF arm's defaults are sized for minutes (docs/tuning.md); given ones win."""
    args = tune.parser().parse_args([path, '--holdout', '2'])
    task = tune.build(args)
    assert (args.plants, args.trials) == (plants, trials)
    assert len(task.search_draws[0]) == plants
    args = tune.parser().parse_args([path, '--plants', '3', '--trials', '4', '--holdout', '2'])
    tune.build(args)
    assert (args.plants, args.trials) == (3, 4)
