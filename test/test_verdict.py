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

"""Scenario families and `verdict`: the draws, the held bound, the paired test, the report."""

from dataclasses import replace
import json
import math

from adaptive_regulator.batch import families, two_link
from adaptive_regulator.batch.convergence import settle_time
from adaptive_regulator.core.bounds import bound_breakdown
from adaptive_regulator.core.models import RotatedPlanarArm
from adaptive_regulator.tools.commands import verdict
from adaptive_regulator.tools.lib import gain_search
from adaptive_regulator.tools.lib.gain_search import SearchSpec
from adaptive_regulator.tools.lib.scenario import load_scenario
import numpy as np
import pytest
import yaml

PAPER = 'config/paper_two_link.yaml'
SIM_LENGTHS = np.array([1.8, 0.81])


@pytest.fixture(scope='module')
def paper():
    setup = load_scenario(PAPER)
    return setup.config.with_setpoint(two_link.SETPOINT), setup.plant.link_masses


def test_mcnemar_on_a_constructed_case():
    """10 plants converge only under a, 0 only under b: p = 2 / 2^10; ties of the pair drop."""
    a = np.array([True] * 10 + [True] * 5 + [False] * 7)
    b = np.array([False] * 10 + [True] * 5 + [False] * 7)
    assert verdict.mcnemar(a, b) == (10, 0, pytest.approx(2 / 2 ** 10))
    # 7 against 2: p = 2 P(X <= 2), X ~ Binomial(9, 1/2), written out.
    a = np.array([True] * 7 + [False] * 2 + [True] * 3)
    b = np.array([False] * 7 + [True] * 2 + [True] * 3)
    by_hand = 2 * sum(math.comb(9, k) for k in range(3)) / 2 ** 9
    assert verdict.mcnemar(a, b) == (7, 2, pytest.approx(by_hand))
    assert verdict.mcnemar(b, a) == (2, 7, pytest.approx(by_hand))
    assert verdict.mcnemar(a, a) == (0, 0, 1.0)


def test_verdict_line_says_helps_harms_or_no_difference():
    assert 'helps' in verdict.verdict_line('x', 0.1, (10, 0, 0.002))
    assert 'harms' in verdict.verdict_line('x', -0.1, (0, 10, 0.002))
    assert 'no significant difference' in verdict.verdict_line('x', 0.01, (3, 1, 0.625))
    held = verdict.verdict_line('x', 0.1, (10, 0, 0.002), moved=0.004)
    assert 'helps' in held and 'in effect off and the difference comes from the other' in held
    assert 'in effect off' not in verdict.verdict_line('x', 0.1, (10, 0, 0.002), moved=0.2)


def test_a_nan_trace_never_counts_as_converged():
    fig = {'settle': np.array([1.0, np.nan, 29.5])}
    np.testing.assert_array_equal(verdict.converged_plants(fig, 30.0), [True, False, False])
    t = np.arange(5.0)
    assert settle_time(t, np.array([1.0, 0.0, 0.0, 0.0, np.nan]), 0.5) is None    # compare
    assert settle_time(t, np.array([1.0, 0.0, np.nan, 0.0, 0.0]), 0.5) == 3.0


@pytest.mark.parametrize('name', sorted(families.FAMILIES))
def test_family_draws_lie_in_the_controller_box(paper, name):
    config, masses = paper
    fam = families.FAMILIES[name]
    cfg = families.controller_config(config, fam, SIM_LENGTHS)
    draw, _ = two_link.draw(config, masses, 400, np.random.default_rng(2), fam=fam,
                            sim_lengths=SIM_LENGTHS)
    plants, est, q0 = draw.plants, draw.estimates, draw.q0
    truth = plants.lengths if plants.kinematics is None else plants.kinematics
    assert cfg.phi_j_box.contains(truth) and cfg.phi_j_box.contains(est.phi_j_hat)
    assert cfg.phi_box.contains(est.phi_hat)
    # The true arm's end point, as the controller's model computes it, is the family's.
    q = q0[:5]
    x = cfg.model.forward_kinematics(q, truth[:5])
    angles = np.cumsum(q, 1)
    ends = plants.lengths[:5, None, :] * np.stack([np.cos(angles), np.sin(angles)], 1)
    if fam.camera_deg:
        th = np.arctan2(truth[:5, 2], truth[:5, 0])
        assert np.all(np.abs(th) <= np.radians(fam.camera_deg) + 1e-12)
        rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        np.testing.assert_allclose(x, np.einsum('ijk,kj->ki', rot, ends.sum(2)), atol=1e-12)
    elif fam.bend_deg:
        be = np.arctan2(truth[:5, 3], truth[:5, 1])
        tip = plants.lengths[:5, 1, None] * np.column_stack([np.cos(q.sum(1) + be),
                                                             np.sin(q.sum(1) + be)])
        np.testing.assert_allclose(x, ends[:, :, 0] + tip, atol=1e-12)
    else:
        np.testing.assert_allclose(x, ends.sum(2), atol=1e-12)
    if fam.setpoints:
        r = np.linalg.norm(plants.setpoints, axis=1)
        (l1, l2) = plants.lengths.T
        assert np.all((np.abs(l1 - l2) + two_link.REACH_MARGIN <= r)
                      & (r <= l1 + l2 - two_link.REACH_MARGIN))
    if fam.l2_scale:
        assert cfg.phi_j_box.upper[1] == pytest.approx(2.5 * SIM_LENGTHS[1])


def test_the_paper_family_is_the_default_draw(paper):
    config, masses = paper
    a, _ = two_link.draw(config, masses, 50, np.random.default_rng(5))
    paper_family = families.FAMILIES['paper']
    b, _ = two_link.draw(config, masses, 50, np.random.default_rng(5), fam=paper_family)
    np.testing.assert_array_equal(a.plants.lengths, b.plants.lengths)
    np.testing.assert_array_equal(a.estimates.phi_j_hat, b.estimates.phi_j_hat)
    assert b.plants.kinematics is None and b.plants.setpoints is None
    assert families.controller_config(config, paper_family, SIM_LENGTHS) is config


def test_a_held_estimate_bounds_with_its_own_values(paper):
    """Gamma 0: the box shrinks to the estimates, so a believed b = 0 adds nothing."""
    config, masses = paper
    fam = families.FAMILIES['camera60']
    cfg = families.controller_config(config, fam, SIM_LENGTHS)
    assert isinstance(cfg.model, RotatedPlanarArm)
    est = two_link.draw(config, masses, 300, np.random.default_rng(1), fam=fam,
                        sim_lengths=SIM_LENGTHS)[0].estimates
    static = verdict.held(cfg, verdict.VARIANTS[0], est)
    assert not static.gamma_dynamic.any() and not static.gamma_kinematic.any()
    np.testing.assert_array_equal(static.phi_j_box.abs_max[2:], 0.0)
    held_kin = bound_breakdown(static).kinematic_per_kp
    box_kin = bound_breakdown(cfg).kinematic_per_kp
    assert np.all(held_kin < box_kin)
    # With its own box, the b columns (|b| <= L sin 60 deg) are what the adaptive law pays.
    np.testing.assert_allclose(box_kin, [2.0 + 1.0 + 2.0 * np.sin(np.radians(60))
                                         + 1.0 * np.sin(np.radians(60)),
                                         1.0 + np.sin(np.radians(60))])
    full = verdict.held(cfg, verdict.VARIANTS[3], est)
    assert full is cfg


def test_command_writes_the_report(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    limits = tmp_path / 'limits.yaml'
    limits.write_text(yaml.safe_dump({'regulator': {'ros__parameters': {
        'effort_limits': [450.0, 150.0]}}}))
    assert verdict.main([PAPER, str(limits), '--family', 'tool_bend45', '--plants', '8',
                         '--holdout', '8', '--duration', '2', '--trials', '3',
                         '--workers', '1']) == 0
    folder = next(p for p in tmp_path.iterdir() if p.is_dir())
    summary = json.loads((folder / 'summary.json').read_text())['families']['tool_bend45']
    names = [v.name for v in verdict.VARIANTS]
    assert set(names) <= set(summary)
    assert summary['static']['gains']['gamma_dynamic'] == [0.0, 0.0]
    assert summary['kinematic_off']['gains']['gamma_kinematic'] == [0.0] * 4
    assert len(summary['mcnemar']) == 10
    assert set(summary['ablations']) == {'friction_off', 'kinematic_off'}
    assert "against its own gains with kinematic_off's Gamma at 0: " in (
        folder / 'verdict.md').read_text()
    assert summary['verdict_full'] == max(('full', 'full_warm'),
                                          key=lambda n: summary[n]['search_value'])
    for name in names:                          # every variant inside the same limits
        assert np.all(np.array(summary[name]['bound']) <= [450.0, 150.0])
    records = [json.loads(line) for line in (folder / 'trials.jsonl').read_text().splitlines()]
    assert {r['variant'] for r in records} == set(names)
    text = (folder / 'verdict.md').read_text()
    assert '| kinematic_off vs full_warm |' in text
    assert f"- {summary['verdict_full']} against kinematic_off: kinematic adaptation" in text
    assert (folder / 'verdict_tool_bend45.png').stat().st_size > 0
    assert 'tool_bend45: variant 5/5' in capsys.readouterr().err


def test_warm_start_tries_the_given_gains_first(paper):
    """full_warm's search starts from kinematic_off's winner: it is a trial of the search."""
    config, masses = paper
    draw, _ = two_link.draw(config, masses, 6, np.random.default_rng(3))
    config = replace(config, effort_limits=np.array([450.0, 150.0]))
    start = {'kp': np.array([50.0, 40.0]), 'kv': np.array([5.0, 2.0]),
             'epsilon': np.array([0.05]), 'gamma_dynamic': np.array([10.0, 10.0]),
             'gamma_kinematic': np.zeros(2)}
    records = []
    gain_search.search(SearchSpec(config, [draw], 1e-3, 1.5, 3, 0,
                                  start=[verdict.starting_gains(start)]), records.append)
    np.testing.assert_allclose(records[1]['gains']['kp'], [50.0, 40.0])
    np.testing.assert_allclose(records[1]['gains']['gamma_kinematic'],
                               gain_search.RANGES['gamma_kinematic'][0])


def test_candidates_from_an_earlier_run_fit_the_layout(paper, tmp_path, monkeypatch, capsys):
    config, _ = paper
    gains = {'kp': [50.0, 40.0], 'kv': [5.0, 2.0], 'epsilon': [0.05],
             'gamma_dynamic': [10.0, 10.0], 'gamma_kinematic': [0.0, 0.0]}
    turned = dict(gains, gamma_kinematic=[0.0] * 4)
    summary = {'families': {'paper': {'kinematic_off': {'gains': gains}},
                            'camera30': {'kinematic_off': {'gains': turned}},
                            'wide_length': {'kinematic_off': {'error': 'no gains fit'}}}}
    found = verdict.earlier_gains(summary, verdict.VARIANTS[2], config)
    assert len(found) == 1                      # the [a, b] layout does not fit two_link
    np.testing.assert_allclose(found[0]['gamma_kinematic'],
                               gain_search.RANGES['gamma_kinematic'][0])
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    assert verdict.main([PAPER, '--candidates', str(tmp_path / 'missing.json')]) == 2
    assert 'error: --candidates: cannot read' in capsys.readouterr().err
