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
URDF plants drawn from the boxes and simulated by PyBullet in DIRECT mode, for `tune`.

    python -m adaptive_regulator.tools.urdf_trials PARAMS.yaml [--plants N]
        [--duration T] [--repeat R]

measures what a tuning trial costs (docs/tuning.md, "URDF arms").

A draw varies what the controller's boxes leave open (docs/tuning.md, "URDF
arms"): each chain link's mass by a factor uniform in [mass_scale_lower,
mass_scale_upper] (its inertia with it), and the uncertain lengths (the phi_J
components) uniform in the phi_J box, as joint origins of a varied URDF
(sim_bridge/arm_urdf.varied_urdf).  The initial estimates are uniform in their
boxes and the friction is the sim section's, as montecarlo.draw does; q0 is
the sim section's initial_positions, at rest.

Each plant is a body of its own in a PyBullet DIRECT client, stepped with the
core's regulator.step, the law the node runs, with no DDS: per sample, the
measured x = R_c p_tool, then eq. (11) after the adaptation step (eq. 14-16,
dt = 0 at the first sample).  A chunk of plants shares one client and one
batched regulator.step (one row per plant: the Python overhead of the 7-joint
regressors is paid once per chunk); the chunks are mapped over an Executor.
"""

import argparse
from dataclasses import dataclass, replace
import json
import os
import sys
import tempfile
import threading
import time

import numpy as np
import pybullet
from sim_bridge.arm_urdf import varied_urdf
from sim_bridge.pybullet_arm import PyBulletArm

from . import montecarlo
from .scenario import load_scenario
from .workers import join, pool, take, worker_slices
from ..core.regulator import Estimates, step

CHUNK = 16              # plants per chunk: about 50 us of controller per plant-step


@dataclass(frozen=True)
class UrdfPlants:
    """
    N URDF plants: the controller's file with per-link mass factors and drawn lengths.

    mass_scale (N, links) multiplies the masses of ``links`` (the model's chain
    links); phi_j (N, p2) holds the true phi_J (names ``phi_j_names``, 'known' = 1).
    """

    urdf_path: str
    tip_link: str
    tool_offset: tuple
    gravity: float
    camera_rotation: np.ndarray
    friction: object            # the sim section's JointFriction
    links: tuple
    phi_j_names: tuple
    mass_scale: np.ndarray
    phi_j: np.ndarray

    def __len__(self):
        """Return the number of plants."""
        return len(self.mass_scale)

    def __getitem__(self, index):
        """Return the plants selected by ``index`` (a slice or index array)."""
        return replace(self, mass_scale=self.mass_scale[index], phi_j=self.phi_j[index])

    def plant(self, i):
        """Return (URDF text, tool offset) of plant ``i``."""
        origins, tool = {}, np.array(self.tool_offset, dtype=float)
        for name, value in zip(self.phi_j_names, self.phi_j[i]):
            if name == 'known':
                continue
            owner, axis = name.rsplit('.', 1)
            if owner == 'tool':
                tool['xyz'.index(axis)] = value
            else:
                origins.setdefault(owner, {})['xyz'.index(axis)] = value
        scale = dict(zip(self.links, self.mass_scale[i]))
        return varied_urdf(self.urdf_path, scale, origins), tool


def _plants(config, setup, mass_scale, phi_j):
    model = config.model
    return UrdfPlants(setup.plant.urdf_path, setup.plant.tip_link, tuple(setup.plant.tool_offset),
                      model.gravity, model.camera_rotation, setup.plant, model.link_names,
                      model.phi_j_names, mass_scale, phi_j)


def draw(config, setup, count, rng):
    """
    Return (plants, estimates, q0) for ``count`` random URDF plants (see the module).

    ``setup`` is the tools/scenario.Setup of the YAML: its mass_scale box, its
    sim section's friction and q0.  Unlike montecarlo.draw, no reach test: a
    redundant arm has no closed-form workspace (docs/tuning.md, "URDF arms").
    """
    (lower, upper), model, box = setup.mass_scale, config.model, config.phi_j_box
    mass_scale = rng.uniform(lower, upper, (count, len(model.link_names)))
    phi_j = rng.uniform(box.lower, box.upper, (count, model.p2))
    estimates = Estimates(rng.uniform(config.phi_box.lower, config.phi_box.upper,
                                      (count, model.p)),
                          rng.uniform(box.lower, box.upper, (count, model.p2)))
    return _plants(config, setup, mass_scale, phi_j), estimates, np.tile(setup.q0, (count, 1))


def nominal_draw(config, setup):
    """Return the YAML's own scenario as a draw of one: the URDF's truth, its estimates."""
    model = config.model
    plants = _plants(config, setup, np.ones((1, len(model.link_names))),
                     model.phi_j_values()[None])
    return plants, Estimates(setup.estimates.phi_hat[None],
                             setup.estimates.phi_j_hat[None]), setup.q0[None]


_local = threading.local()      # one PyBullet client per worker thread, for the whole run


def _client():
    if getattr(_local, 'client', None) is None:
        _local.client = pybullet.connect(pybullet.DIRECT)
    return _local.client


def _load(plants, q0, dt, client):
    """Load every plant of ``plants`` into ``client`` (emptied first); return the arms."""
    pybullet.resetSimulation(physicsClientId=client)
    arms = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(len(plants)):
            text, tool = plants.plant(i)
            path = os.path.join(tmp, f'plant{i}.urdf')
            with open(path, 'w', encoding='utf-8') as stream:
                stream.write(text)
            arms.append(PyBulletArm(path, plants.tip_link, tool, [0.0, 0.0, -plants.gravity],
                                    plants.friction, q0[i], np.zeros(len(q0[i])), dt,
                                    client=client))
    return arms


def run_chunk(config, plants, estimates, q0, dt, steps):
    """
    Run one chunk in this worker's client; return what engine.run_chunk returns.

    (final |e|, last sample index with |e| >= 1 mm, peak |tau|, finite, the estimates
    at the end), per plant.  A plant whose error, torque or state turns non-finite
    is marked so and removed from the client (so a NaN cannot reach the other
    bodies), its figures frozen; a picklable top-level function, so any
    concurrent.futures Executor (a dask Client's get_executor()) can map it.
    """
    arms = _load(plants, q0, dt, _client())
    count, n = q0.shape
    rc = plants.camera_rotation
    phi, phi_j = estimates.phi_hat.copy(), estimates.phi_j_hat.copy()
    q, qdot, x = np.empty((count, n)), np.empty((count, n)), np.empty((count, 3))
    err, last_above = np.full(count, np.inf), np.full(count, -1)
    peak, finite = np.zeros((count, n)), np.ones(count, dtype=bool)
    with np.errstate(over='ignore', invalid='ignore', divide='ignore'):   # counted in finite
        for k in range(steps):
            live = np.flatnonzero(finite)
            if not live.size:
                break
            for i in live:
                q[i], qdot[i] = arms[i].state()
                x[i] = rc @ arms[i].end_effector_position()
            est, tau, e = step(config, Estimates(phi[live], phi_j[live]), q[live], qdot[live],
                               x[live], 0.0 if k == 0 else dt)
            phi[live], phi_j[live] = est.phi_hat, est.phi_j_hat
            err[live] = np.linalg.norm(e, axis=1)
            last_above[live[err[live] >= montecarlo.TOLERANCE]] = k
            peak[live] = np.maximum(peak[live], np.abs(tau))
            ok = np.isfinite(err[live]) & np.isfinite(tau).all(1)
            for i, good, torque in zip(live, ok, tau):
                if good:
                    arms[i].apply(torque)
            pybullet.stepSimulation(physicsClientId=arms[0].client)
            for i, good in zip(live, ok):
                arms[i].refresh()
                finite[i] = good and arms[i].finite()
                if not finite[i]:
                    arms[i].close()
    return err, last_above, peak, finite, Estimates(phi, phi_j)


def run(config, plants, estimates, q0, dt, steps, executor=None, chunk=CHUNK):
    """
    Run the plants in chunks of at most ``chunk``; return the joined run_chunk results.

    In this process, or mapped over ``executor`` (tools/workers.py) with at least as
    many chunks as cores, when there are as many plants, so that no worker idles.
    """
    parts = worker_slices(len(q0), chunk)
    tasks = [(config, *take(plants, estimates, q0, sl), dt, steps) for sl in parts]
    return join([run_chunk(*task) for task in tasks] if executor is None else
                [job.result() for job in [executor.submit(run_chunk, *task) for task in tasks]])


def main(argv=None):
    """Time trials of N plants x T s: chunks as tune makes them, against 1 plant each."""
    parser = argparse.ArgumentParser(prog='urdf_trials', description=main.__doc__)
    parser.add_argument('params', nargs='+', help='parameter YAML of a model: urdf arm')
    parser.add_argument('--plants', type=int, default=16)
    parser.add_argument('--duration', type=float, default=2.0, help='T [s]')
    parser.add_argument('--repeat', type=int, default=2, help='A/B pairs, interleaved')
    args = parser.parse_args(argv)
    setup = load_scenario(*args.params)
    if setup.mass_scale is None:
        parser.error("the model is not 'urdf'")
    draw_ = draw(setup.config, setup, args.plants, np.random.default_rng(0))
    steps = int(round(args.duration / setup.dt)) + 1
    results = {'batched': [], 'one plant per chunk': []}
    with pool() as executor:
        run(setup.config, *draw_, setup.dt, 2, executor, chunk=1)       # start the workers
        for _ in range(args.repeat):
            for name, chunk in (('batched', CHUNK), ('one plant per chunk', 1)):
                start = time.perf_counter()
                run(setup.config, *draw_, setup.dt, steps, executor, chunk=chunk)
                results[name].append(time.perf_counter() - start)
    out = {'plants': args.plants, 'duration_s': args.duration, 'workers': os.cpu_count(),
           'load_average': os.getloadavg()[0]}
    for name, walls in results.items():
        out[name] = {'wall_s': walls, 'plant_steps_per_s': args.plants * steps / min(walls),
                     'wall_per_plant_second_s': min(walls) / (args.plants * args.duration)}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
