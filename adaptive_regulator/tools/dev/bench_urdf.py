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
The URDF engines' speed beside the simplest PyBullet loop a user would write.

    python -m adaptive_regulator.tools.dev.bench_urdf PARAMS.yaml [--plants N]
        [--duration T] [--copies C] [--short T] [--repeat R]

times, interleaved in one run: the 'serial' engine (batch/serial_compiled.py) on N
plants x T s, in this process on every core; a bare PyBullet loop of C arms in one
DIRECT client under a numpy joint PD torque; and the 'pybullet' engine (PyBullet
with regulator.step) in worker processes.  Prints plant_steps_per_s of each
(docs/performance.md, "URDF arms").
"""

import argparse
import json
import os
import sys
import time

import numba
import numpy as np
import pybullet

from ..lib.scenario import find_config, load_scenario
from ...batch import serial_compiled, urdf_plants
from ...batch.convergence import steps_of
from ...batch.simulate import simulate
from ...batch.workers import pool
from ...params.build import urdf_file

IIWA = find_config('config/kuka_iiwa.yaml')


def bare_pybullet(urdf_path, q0, copies, steps, dt, kp=100.0, kd=10.0):
    """
    Step ``copies`` arms in one DIRECT client under a numpy joint PD torque; return the seconds.

    Default engine settings, the velocity motors released, one getJointStates and
    one setJointMotorControlArray per arm and step, one stepSimulation per step.
    """
    client = pybullet.connect(pybullet.DIRECT)
    try:
        call = {'physicsClientId': client}
        pybullet.setTimeStep(dt, **call)
        pybullet.setGravity(0.0, 0.0, -9.81, **call)
        # Two metres apart: arms that overlap would spend the step in contact detection.
        bodies = [pybullet.loadURDF(urdf_path, [2.0 * (i % 8), 2.0 * (i // 8), 0.0],
                                    useFixedBase=True, **call) for i in range(copies)]
        joints = [j for j in range(pybullet.getNumJoints(bodies[0], **call))
                  if pybullet.getJointInfo(bodies[0], j, **call)[2] != pybullet.JOINT_FIXED]
        for body in bodies:
            pybullet.setJointMotorControlArray(body, joints, pybullet.VELOCITY_CONTROL,
                                               forces=[0.0] * len(joints), **call)
            for j, value in zip(joints, q0):
                pybullet.resetJointState(body, j, value, 0.0, **call)
        target = np.asarray(q0, dtype=float) + 0.1
        start = time.perf_counter()
        for _ in range(steps):
            for body in bodies:
                states = pybullet.getJointStates(body, joints, **call)
                q = np.array([s[0] for s in states])
                qdot = np.array([s[1] for s in states])
                tau = kp * (target - q) - kd * qdot
                pybullet.setJointMotorControlArray(body, joints, pybullet.TORQUE_CONTROL,
                                                   forces=tau.tolist(), **call)
            pybullet.stepSimulation(**call)
        return time.perf_counter() - start
    finally:
        pybullet.disconnect(client)


def one_round(setup, serial_draw, steps, copies, short, pybullet=None):
    """
    Return {path: wall seconds} of one round of the paths timed here.

    'serial' on ``serial_draw`` for ``steps``, 'bare_pybullet' (``copies`` arms for
    ``short`` steps), and with ``pybullet`` = (Draw, executor) the 'pybullet' engine
    on that draw for ``short`` steps.
    """
    start = time.perf_counter()
    simulate(setup.config, serial_draw, setup.dt, steps, 'serial')
    walls = {'serial': time.perf_counter() - start,
             'bare_pybullet': bare_pybullet(urdf_file(setup.plant.urdf_path), setup.q0,
                                            copies, short, setup.dt)}
    if pybullet is not None:
        start = time.perf_counter()
        simulate(setup.config, pybullet[0], setup.dt, short, 'pybullet', pybullet[1])
        walls['pybullet'] = time.perf_counter() - start
    return walls


def urdf_rates(params=IIWA, plants=64, seconds=0.5, copies=16, short=0.1):
    """
    Return the iiwa's plant-steps/s in the 'serial' engine and in the bare PyBullet loop.

    One round of each in this process (for `bench --core`); the engine's warm-up is
    timed apart and left out.
    """
    setup = load_scenario(params)
    draw = urdf_plants.draw(setup.config, setup, plants, np.random.default_rng(0))
    warm = serial_compiled.warm_up()
    steps, bare_steps = steps_of(seconds, setup.dt), steps_of(short, setup.dt)
    walls = one_round(setup, draw, steps, copies, bare_steps)
    return {'urdf_plant_steps_per_s': plants * steps / walls['serial'],
            'urdf_bare_pybullet_plant_steps_per_s': copies * bare_steps / walls['bare_pybullet'],
            'urdf_engine_warm_up_s': warm}


def parser():
    """Return the command's argument parser."""
    out = argparse.ArgumentParser(prog='bench_urdf', description=__doc__.split('\n\n')[0])
    out.add_argument('params', nargs='+', help='parameter YAML of a model: urdf arm')
    out.add_argument('--plants', type=int, default=256, help="plants of the 'serial' engine")
    out.add_argument('--duration', type=float, default=2.0, help="T [s] of the 'serial' engine")
    out.add_argument('--copies', type=int, default=16, help='arms in the bare PyBullet loop')
    out.add_argument('--trial-plants', type=int, default=8,
                     help="plants of the 'pybullet' engine")
    out.add_argument('--short', type=float, default=0.25,
                     help="T [s] of the bare loop and the 'pybullet' engine")
    out.add_argument('--repeat', type=int, default=3, help='rounds, interleaved')
    return out


def main(argv=None):
    """Time the three, interleaved; print their figures as JSON; return the exit code."""
    args = parser().parse_args(argv)
    setup = load_scenario(*args.params)
    if setup.mass_scale is None:
        print("error: bench_urdf: the model is not 'urdf'", file=sys.stderr)
        return 2
    config, dt, rng = setup.config, setup.dt, np.random.default_rng(0)
    big = urdf_plants.draw(config, setup, args.plants, rng)
    small = urdf_plants.draw(config, setup, args.trial_plants, rng)
    steps, short = steps_of(args.duration, dt), steps_of(args.short, dt)
    walls = {'serial': [], 'bare_pybullet': [], 'pybullet': []}
    out = {'warm_up_s': serial_compiled.warm_up(), 'numba_threads': numba.get_num_threads()}
    with pool() as executor:
        simulate(config, small, dt, 2, 'pybullet', executor)          # start the workers
        for _ in range(args.repeat):
            for name, wall in one_round(setup, big, steps, args.copies, short,
                                        (small, executor)).items():
                walls[name].append(wall)
    work = {'serial': args.plants * steps, 'bare_pybullet': args.copies * short,
            'pybullet': args.trial_plants * short}
    out.update({'cores': os.cpu_count(), 'load_average': os.getloadavg()[0]})
    for name, wall in walls.items():
        out[name] = {'plant_steps': work[name], 'wall_s': wall,
                     'plant_steps_per_s': work[name] / min(wall)}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
