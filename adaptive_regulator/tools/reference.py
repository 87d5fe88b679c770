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
Reference simulation: the regulator on the analytic plant, no ROS involved.

    reference PARAMS.yaml [--duration S]
        [--summary OUT.json] [--trace OUT.csv] [--plot OUT.png]

Without output options it writes all three into a new folder under runs/
and prints that folder.  The loop per step: measure, adapt over dt and
compute tau (controller), hold tau for one plant step (zero-order hold), as
the lockstep DDS loop does.
"""

import argparse
import sys
import time

import numpy as np

from .analysis import headline, summarize, write_outputs
from .runs import new_run_dir
from .scenario import load_scenario
from ..core.bounds import check_effort_limits, gain_conditions
from ..core.errors import ConfigError
from ..core.plant import PlanarPlant
from ..core.regulator import DixonRegulator, Estimates, lyapunov


def simulate(config, estimates, plant, q0, qdot0, dt, duration, progress=None, controller=None):
    """
    Run the closed loop; return a dict of arrays (t, q, qdot, x, e, tau, phi_hat, ...).

    ``controller`` (any object with ``step(q, qdot, x, dt) -> (tau, e)``) replaces
    the regulator built from (config, estimates); phi_hat, phi_j_hat and V are
    recorded for a DixonRegulator only.  The camera sees config.model's h(q; phi_J).
    """
    steps = int(round(duration / dt)) + 1
    model = config.model
    phi, phi_j = plant.true_phi(model)
    reg = DixonRegulator(config, estimates) if controller is None else controller
    adaptive = isinstance(reg, DixonRegulator)
    n, m = model.n, model.m
    out = {'t': np.arange(steps) * dt, 'q': np.empty((steps, n)), 'qdot': np.empty((steps, n)),
           'x': np.empty((steps, m)), 'e': np.empty((steps, m)), 'tau': np.empty((steps, n))}
    if adaptive:
        out.update(phi_hat=np.empty((steps, model.p)), phi_j_hat=np.empty((steps, model.p2)))
        mass = np.empty((steps, n, n))              # M(q) at each step, for V below
    q, qdot = np.array(q0, dtype=float), np.array(qdot0, dtype=float)
    report_every = max(1, int(round(5.0 / dt)))
    for k in range(steps):
        x = model.forward_kinematics(q, phi_j)      # the camera measures the true arm
        tau, e = reg.step(q, qdot, x, dt if k else 0.0)
        out['q'][k], out['qdot'][k], out['x'][k], out['e'][k], out['tau'][k] = q, qdot, x, e, tau
        terms = plant.terms(q, qdot)
        if adaptive:
            est = reg.estimates
            out['phi_hat'][k], out['phi_j_hat'][k], mass[k] = est.phi_hat, est.phi_j_hat, terms[0]
        if progress and k % report_every == 0:
            progress(k * dt, float(np.linalg.norm(e)), float(np.abs(out['tau'][:k + 1]).max()))
        q, qdot = plant.step(q, qdot, tau, dt, terms)
    if adaptive:                                    # V at every step, in one batched call
        out['V'] = lyapunov(config, Estimates(out['phi_hat'], out['phi_j_hat']), out['q'],
                            out['qdot'], out['x'], mass, phi, phi_j)
    out['phi_true'], out['phi_j_true'] = phi, phi_j
    return out


def inertia_bounds(plant, samples=256, seed=0):
    """Return sampled (m1, m2) of eq. (4), extreme eigenvalues of M(q); None without M(q)."""
    if not isinstance(plant, PlanarPlant):
        return None
    rng = np.random.default_rng(seed)
    eig = [np.linalg.eigvalsh(plant.mass_matrix(q))
           for q in rng.uniform(-np.pi, np.pi, (samples, plant.n))]
    return float(min(v[0] for v in eig)), float(max(v[-1] for v in eig))


def main(argv=None):
    """Command-line entry point; returns the process exit code."""
    parser = argparse.ArgumentParser(prog='reference',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('params', nargs='+',
                        help='parameter YAML with regulator: and sim: sections; later files '
                        'override earlier ones')
    parser.add_argument('--duration', type=float, default=40.0, help='simulated time [s]')
    parser.add_argument('--summary', help='JSON summary path')
    parser.add_argument('--trace', help='CSV trace path')
    parser.add_argument('--plot', help='PNG plot path')
    parser.add_argument('--quiet', action='store_true', help='no progress lines')
    args = parser.parse_args(argv)
    try:
        config, estimates, plant, q0, qdot0, dt, allow, *_ = load_scenario(*args.params)
        if not isinstance(plant, PlanarPlant):
            raise ConfigError('urdf_path', 'the reference simulation has only the analytic '
                              'planar plant; run a URDF arm with the PyBullet plant '
                              '(demo --config ...)')
        bound = check_effort_limits(config, allow)
    except ValueError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    if not (args.summary or args.trace or args.plot):
        run = new_run_dir('reference')
        args.summary, args.trace, args.plot = (str(run / f) for f in
                                               ('summary.json', 'trace.csv', 'plot.png'))
    print(f'a-priori per-joint torque bound [N m]: {np.round(bound, 2).tolist()}', file=sys.stderr)

    def progress(t, err, peak):
        print(f't = {t:6.1f} s   |e| = {err * 1000:9.3f} mm   peak |tau| = {peak:7.2f} N m',
              file=sys.stderr)

    start = time.perf_counter()
    trace = simulate(config, estimates, plant, q0, qdot0, dt, args.duration,
                     None if args.quiet else progress)
    wall = time.perf_counter() - start
    summary = summarize(trace, config)
    summary['wall_time_s'] = wall
    summary['gain_conditions'] = gain_conditions(config, inertia_bounds(plant))
    write_outputs(trace, summary, 'reference simulation: ' + ' + '.join(args.params),
                  args.summary, args.trace, args.plot)
    print(f'{headline(summary)}, {wall:.1f} s wall', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
