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
The closed loop, written once for every Python engine: measure, adapt and compute tau, hold.

Per sample k: the stepper reports (q, qdot, x) of every plant, the controller steps
over the elapsed dt (0 at k = 0; core/regulator.py, eqs. 11 and 14-16) and the
stepper holds its tau for one plant step (zero-order hold), as the lockstep DDS loop
does.  A stepper is any object with measure() -> (q, qdot, x), step(tau), finite()
and close(): TwoLinkBatch.start, urdf_plants.PyBulletStepper, PlanarStepper below.
"""

import numpy as np

from .convergence import TOLERANCE
from .draws import BatchResult
from ..core.regulator import DixonRegulator, Estimates, lyapunov


def closed_loop(controller, stepper, dt, steps, observe=None):
    """
    Run ``steps`` samples of ``controller`` on ``stepper``; return a BatchResult.

    ``controller`` has step(q, qdot, x, dt) -> (tau, e) over (N, .) rows and an
    ``estimates`` attribute (DixonRegulator, or a baseline of tools/lib/baselines.py).
    ``observe(k, q, qdot, x, tau, e)``, optional, sees every sample.  A plant whose
    error, torque or state turns non-finite is marked so (a NaN error is not >= 1 mm,
    so without the mark it would read as settled); np.maximum carries a NaN into the
    peak, and a non-finite state makes e or tau non-finite at the next sample.
    """
    last_above = None
    with np.errstate(over='ignore', invalid='ignore', divide='ignore'):   # counted in finite
        for k in range(steps):
            q, qdot, x = stepper.measure()
            tau, e = controller.step(q, qdot, x, 0.0 if k == 0 else dt)
            err = np.linalg.norm(e, axis=-1)
            if last_above is None:
                last_above = np.full(len(err), -1)
                peak, finite = np.zeros_like(tau), np.ones(len(err), dtype=bool)
            last_above[err >= TOLERANCE] = k
            np.maximum(peak, np.abs(tau), out=peak)
            finite &= np.isfinite(err)
            if observe is not None:
                observe(k, q, qdot, x, tau, e)
            stepper.step(tau)
    finite &= np.isfinite(peak).all(1) & stepper.finite()
    est = getattr(controller, 'estimates', None)
    return BatchResult(err, last_above, peak, finite, est)


class PlanarStepper:
    """One PlanarPlant (core/plant.py) as a batch of one, seen through its true phi_J."""

    def __init__(self, plant, model, q0, qdot0, dt):
        self.plant, self.model, self.dt = plant, model, dt
        self.phi_j = plant.true_phi(model)[1]
        self.q, self.qdot = np.array(q0, dtype=float), np.array(qdot0, dtype=float)
        self.terms = None       # (M(q), bias) of the state measured last, reused by step

    def measure(self):
        """Return (q, qdot, x) as rows of one plant."""
        self.terms = self.plant.terms(self.q, self.qdot)
        x = self.model.forward_kinematics(self.q, self.phi_j)    # the camera sees the truth
        return self.q[None], self.qdot[None], x[None]

    def step(self, tau):
        """Hold tau (1, n) over one step of the analytic plant."""
        self.q, self.qdot = self.plant.step(self.q, self.qdot, tau[0], self.dt, self.terms)

    def finite(self):
        """Return (1,): whether the state is finite."""
        return np.array([np.isfinite(self.q).all() and np.isfinite(self.qdot).all()])

    def close(self):
        """Nothing to release."""


def reference_trace(setup, duration, progress=None, controller=None):
    """
    Run one PlanarPlant in closed loop; return a dict of arrays (t, q, qdot, x, e, tau, ...).

    The reference simulation of the `reference` command.  ``setup`` has the config,
    estimates, plant (a PlanarPlant), q0, qdot0 and dt of a scenario (the Setup of
    tools/lib/scenario.py).  ``controller`` (any object
    with ``step(q, qdot, x, dt) -> (tau, e)`` over rows) replaces the regulator built
    from (config, estimates); phi_hat, phi_j_hat and V (eq. 35) are recorded for a
    DixonRegulator only.  ``progress(t, |e|, peak |tau|)`` is called every 5 s.
    """
    config, estimates, plant, dt = setup.config, setup.estimates, setup.plant, setup.dt
    steps = int(round(duration / dt)) + 1
    model = config.model
    phi, phi_j = plant.true_phi(model)
    reg = controller
    if reg is None:
        reg = DixonRegulator(config, Estimates(estimates.phi_hat[None], estimates.phi_j_hat[None]))
    adaptive = isinstance(reg, DixonRegulator)
    keys = ('q', 'qdot', 'x', 'e', 'tau') + (('phi_hat', 'phi_j_hat', 'mass') if adaptive else ())
    rows = {key: [] for key in keys}
    report_every = max(1, int(round(5.0 / dt)))
    stepper = PlanarStepper(plant, model, setup.q0, setup.qdot0, dt)

    def observe(k, q, qdot, x, tau, e):
        for key, value in zip(keys, (q, qdot, x, e, tau)):
            rows[key].append(value[0])
        if adaptive:
            rows['phi_hat'].append(reg.estimates.phi_hat[0])
            rows['phi_j_hat'].append(reg.estimates.phi_j_hat[0])
            rows['mass'].append(stepper.terms[0])      # M(q), for V below
        if progress and k % report_every == 0:
            progress(k * dt, float(np.linalg.norm(e)), float(np.abs(rows['tau']).max()))

    closed_loop(reg, stepper, dt, steps, observe)
    out = {'t': np.arange(steps) * dt, **{key: np.array(rows[key]) for key in keys}}
    if adaptive:                                    # V at every step, in one batched call
        mass = out.pop('mass')
        out['V'] = lyapunov(config, Estimates(out['phi_hat'], out['phi_j_hat']), out['q'],
                            out['qdot'], out['x'], mass, phi, phi_j)
    out['phi_true'], out['phi_j_true'] = phi, phi_j
    return out
