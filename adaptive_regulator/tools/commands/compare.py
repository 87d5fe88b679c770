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
Side-by-side comparison: the adaptive law against the controllers a user would pick instead.

    compare [--duration S] [--scenarios NAME ...]
        [--config-dir DIR]

Every controller runs on the same plant, setpoint and initial state in the
reference simulation.  Writes compare.md (also printed), compare.json and one
plot per scenario into a new run folder.
"""

from dataclasses import dataclass, fields
import json
import pathlib
import sys

import numpy as np

from ..lib.baselines import DataSheetPD, KnownModel, StaticJacobian
from ..lib.runs import new_run_dir
from ..lib.scenario import load_scenario
from ...batch.convergence import settle_time
from ...batch.loop import reference_trace
from ...core.errors import ConfigError
from ...core.models import RotatedPlanarArm
from ...core.plant import PlanarPlant
from ...core.regulator import DixonRegulator, RegulatorConfig
from ...nodes.arguments import Parser, positive_float

# The lengths behind Sec. V's own x_d and q_d = [0, -5.7 deg] (docs/design.md, "The Sec. V
# numbers"): a data-sheet user aims at the paper's q_d; the plant's lengths are [1.80, 0.81] m.
DATASHEET_LENGTHS = (1.799, 0.805)
# The camera angle the regulator's box allows: |theta| <= 30 deg.
CAMERA_RANGE = np.radians(30.0)


@dataclass(frozen=True)
class Scenario:
    """A named scenario: parameter files (in --config-dir), optional camera angle [deg]."""

    name: str
    description: str
    files: tuple
    camera_deg: float = None


SCENARIOS = (
    Scenario('paper', 'Sec. V, friction-free plant', ('paper_two_link.yaml',)),
    Scenario('friction', 'Sec. V with stiction F_s = [0.5, 0.2] N m',
             ('paper_two_link.yaml', 'paper_two_link_friction.yaml')),
    Scenario('tool', 'unknown tool: L2 = 0.972 m, believed 0.81 m',
             ('paper_two_link.yaml', 'unknown_tool_length.yaml')),
    Scenario('camera20', 'Sec. V seen by a camera turned by 20 deg',
             ('paper_two_link.yaml',), 20.0),
    Scenario('camera3', 'Sec. V seen by a camera turned by 3 deg',
             ('paper_two_link.yaml',), 3.0),
)


@dataclass(frozen=True)
class CameraPlant(PlanarPlant):
    """The plant measured by a camera turned by camera_angle [rad] about its viewing axis."""

    camera_angle: float = 0.0

    def true_phi(self, model):
        """Return the true (phi, phi_J) in the layout of a RotatedPlanarArm ``model``."""
        phi, lengths = super().true_phi(model)
        return phi, model.rotated(lengths, self.camera_angle)


def rotated_camera(config, estimates, plant, theta):
    """
    Return (config, estimates, plant) for a camera turned by theta about its axis.

    phi_J = [a, b] (RotatedPlanarArm); its box comes from the length box and
    |theta| <= CAMERA_RANGE: a in [L_lower cos, L_upper], |b| <= L_upper sin.
    The estimates start from the length estimates at theta = 0; Gamma1 is
    the same for a_i and b_i.
    """
    model = RotatedPlanarArm(config.model.n, config.model.gravity)
    box = config.phi_j_box
    sin, cos = np.sin(CAMERA_RANGE), np.cos(CAMERA_RANGE)
    cam_config, cam_est = RegulatorConfig.create(
        model, setpoint=config.setpoint, kp=config.kp, kv=config.kv, epsilon=config.epsilon,
        gamma_dynamic=config.gamma_dynamic,
        gamma_kinematic=np.tile(config.gamma_kinematic, 2),
        phi_initial=estimates.phi_hat, phi_lower=config.phi_box.lower,
        phi_upper=config.phi_box.upper,
        phi_j_initial=model.rotated(estimates.phi_j_hat, 0.0),
        phi_j_lower=np.concatenate([box.lower * cos, -box.upper * sin]),
        phi_j_upper=np.concatenate([box.upper, box.upper * sin]),
        sign_smoothing=config.sign_smoothing)
    values = {f.name: getattr(plant, f.name) for f in fields(PlanarPlant)}
    return cam_config, cam_est, CameraPlant(**values, camera_angle=theta)


def load(scenario, config_dir='config'):
    """Return the Setup of a scenario, its camera turned as the scenario says."""
    paths = [str(pathlib.Path(config_dir) / f) for f in scenario.files]
    setup = load_scenario(*paths)
    config, est, plant = setup.config, setup.estimates, setup.plant
    if scenario.camera_deg is not None:
        config, est, plant = rotated_camera(config, est, plant,
                                            np.radians(scenario.camera_deg))
    return setup._replace(config=config, estimates=est, plant=plant)


def controllers(config, estimates, plant, q0):
    """Return {name: controller}; all share Kp, Kv and the initial estimates."""
    return {'adaptive (Dixon)': DixonRegulator(config, estimates),
            'static Jacobian': StaticJacobian(config, estimates),
            'known model': KnownModel(config, plant),
            'data-sheet PD': DataSheetPD(config, DATASHEET_LENGTHS, q0)}


def figures(trace, bound):
    """Return final |e|, settle time (1 mm), peak |tau| and the bound of one run."""
    err = np.linalg.norm(trace['e'], axis=1)
    peak = np.abs(trace['tau']).max(axis=0)
    within = None if bound is None else bool(np.all(np.abs(trace['tau']) <= bound))
    return {'final_error_m': float(err[-1]),
            'settle_time_1mm_s': settle_time(trace['t'], err),
            'peak_tau': peak.tolist(),
            'torque_bound': None if bound is None else np.asarray(bound).tolist(),
            'within_bound': within}


def run_scenario(scenario, duration, config_dir='config'):
    """Run every controller on one scenario; return ({name: trace}, {name: figures})."""
    setup = load(scenario, config_dir)
    traces, rows = {}, {}
    for name, ctrl in controllers(setup.config, setup.estimates, setup.plant, setup.q0).items():
        traces[name] = reference_trace(setup, duration, controller=ctrl)
        rows[name] = figures(traces[name], ctrl.torque_bound())
    return traces, rows


def markdown(scenario, rows, duration):
    """Return the Markdown table of one scenario."""
    def vec(values):
        return '-' if values is None else ', '.join(f'{v:.1f}' for v in values)

    lines = [f'### {scenario.name}: {scenario.description} ({duration:g} s)', '',
             '| controller | final abs(e) [mm] | settle 1 mm [s] | peak abs(tau) [N m] '
             '| a-priori bound [N m] | within bound |',
             '|---|---:|---:|---:|---:|:---:|']
    for name, row in rows.items():
        settle = row['settle_time_1mm_s']
        within = {None: '-', True: 'yes', False: '**no**'}[row['within_bound']]
        lines.append(f'| {name} | {row["final_error_m"] * 1000:.3f} | '
                     f'{"never" if settle is None else f"{settle:.2f}"} | '
                     f'{vec(row["peak_tau"])} | {vec(row["torque_bound"])} | {within} |')
    return '\n'.join(lines) + '\n'


def plot(scenario, traces, path):
    """Write |e| (log) and the joint torques of every controller, overlaid."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    n = next(iter(traces.values()))['tau'].shape[1]
    fig, axes = plt.subplots(1 + n, 1, figsize=(9, 3 + 2.5 * n), sharex=True)
    for name, trace in traces.items():
        err = np.linalg.norm(trace['e'], axis=1)
        axes[0].semilogy(trace['t'], np.maximum(err, 1e-9), label=name)
        for i in range(n):
            axes[1 + i].plot(trace['t'], trace['tau'][:, i], lw=0.8, label=name)
    axes[0].axhline(1e-3, color='grey', ls=':', label='1 mm')
    axes[0].set_ylabel('|e| [m]')
    axes[0].legend(loc='upper right', fontsize='small')
    for i in range(n):
        axes[1 + i].set_ylabel(f'tau{i + 1} [N m]')
    axes[-1].set_xlabel('t [s]')
    fig.suptitle(f'{scenario.name}: {scenario.description}')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None):
    """Command-line entry point; returns 0, or 2 for a bad input."""
    names = [s.name for s in SCENARIOS]
    parser = Parser(prog='compare',
                    description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=positive_float, default=30.0, help='simulated time [s]')
    parser.add_argument('--scenarios', nargs='+', choices=names, default=names)
    parser.add_argument('--config-dir', default='config', help='folder of the YAML files')
    args = parser.parse_args(argv)
    chosen = [s for s in SCENARIOS if s.name in args.scenarios]
    try:
        for scenario in chosen:          # every input checked before the run folder exists
            load(scenario, args.config_dir)
    except ConfigError as err:
        print(f'error: {scenario.name}: {err}', file=sys.stderr)
        return 2
    run = new_run_dir('compare')
    tables, results = [], {}
    for scenario in chosen:
        print(f'running {scenario.name} ...', file=sys.stderr, flush=True)
        traces, rows = run_scenario(scenario, args.duration, args.config_dir)
        plot(scenario, traces, run / f'{scenario.name}.png')
        tables.append(markdown(scenario, rows, args.duration))
        results[scenario.name] = rows
        print(tables[-1], flush=True)
    (run / 'compare.md').write_text('\n'.join(tables), encoding='utf-8')
    (run / 'compare.json').write_text(json.dumps(results, indent=2) + '\n', encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
