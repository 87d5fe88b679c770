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
The 'serial' engine: a compiled (numba) batch engine for any serial revolute URDF arm.

The plants are urdf_plants.UrdfPlants; ``run_chunk`` returns the BatchResult that
the 'pybullet' engine (PyBullet stepped with regulator.step) returns, in one fused,
allocation-free loop per plant (numba prange over plants, each plant's steps on
fixed-size arrays allocated once).  tools/dev/bench_urdf.py times it beside a bare
PyBullet loop (docs/performance.md, "URDF arms").  Per sample k, as the 'pybullet'
engine does:

- the rotations R_f(q) of the chain frames and the points p_f from the
  plant's true translations t_f (its phi_J), x = R_c p_tool (eq. 3), e = x - x_d;
- the law, compiled/law.py's ``law`` (the controller node's own), on the plant's
  frames: the rotations do not depend on phi_J, so the plant's R_f(q) and z_i are the
  law's;
- the plant of the sim node's PyBullet arm, eq. (2): tau saturated at the
  URDF's effort limits (as the node does), minus the sim section's friction
  F_s sgn(qdot) + F_v qdot (or F_s tanh(qdot / v_s)) and the URDF's joint
  damping d qdot (PyBullet keeps it although PyBulletArm sets jointDamping=0:
  0.5 N m s/rad on each iiwa joint); M(q) by
  composite rigid bodies and C(q, qdot) qdot + G(q) by Newton-Euler, both in
  spatial vectors of the base frame, qddot by a Cholesky solve, then PyBullet's
  semi-implicit Euler step: qdot += dt qddot, q += dt qdot.

Links off the base-tip path that hang from a moving link (a flange, a hand)
ride with it, their joints held at 0 as PyBullet's default motors hold them.
The engine does not model the URDF's joint limits, which PyBullet enforces as
constraints, nor the 'stiction' friction model (refused).  test_serial_compiled
checks the plant against PyBulletArm and the law against regulator.step.
"""

import time
from typing import NamedTuple

import numba
import numpy as np

from .convergence import TOLERANCE
from .draws import BatchResult
from ..compiled.law import axes, frames, kinematics, Law, law, law_arrays, Work
from ..compiled.scalar import clip, cross, FASTMATH, peak, RESYNC, tanh, turn
from ..core.errors import ConfigError
from ..core.regulator import Estimates
from ..core.urdf_bodies import inertial, merge, riders, transform

PIECE = 64              # plants per piece handed to a worker, at most (simulate.py)


class Chain(NamedTuple):
    """
    The arrays of the kernel: the chain's structure, the plants' bodies and the law's layout.

    Frames f = 0..N as in UrdfArm (N chain joints, n of them revolute).  Per
    plant: trans (P, N + 1, 3) the true t_f, mass (P, N + 1), com (P, N + 1, 3)
    and inertia (P, N + 1, 3, 3) of the body that rides on frame f (its link and
    the links hanging from it; about the centre of mass, in frame f's axes).
    """

    joint: np.ndarray           # (N,) revolute joint index of chain joint c, -1 if fixed
    origin_rot: np.ndarray      # (N, 3, 3) R = origin_rot + sin q k1 + (1 - cos q) k2
    origin_k1: np.ndarray
    origin_k2: np.ndarray
    axes: np.ndarray            # (n, 3) joint axes in their child frames
    child: np.ndarray           # (n,) child frame of joint i
    trans: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    gravity: np.ndarray         # (3,) the plant's gravity in the base frame
    coulomb: np.ndarray         # (N, n) F_s of each plant
    viscous: np.ndarray         # (n,) F_v
    damping: np.ndarray         # (n,) the URDF's <dynamics damping>, which PyBullet applies
    smoothing: float            # v_s of the 'tanh' model, 0 for 'sign'
    limits: np.ndarray          # (n,) effort limits, inf where the URDF gives none
    measure: np.ndarray         # (3, 3) x = measure @ p_tool + offset (R_c and the root)
    offset: np.ndarray


def _root_pose(robot, base_link):
    """Return the pose of base_link in the URDF root's frame (PyBullet's world)."""
    parent_joint = {joint.child: joint for joint in robot.joints}
    pose, link = np.eye(4), base_link
    while link in parent_joint:
        joint = parent_joint[link]
        if joint.type != 'fixed':
            raise ConfigError('base_link', f"joint '{joint.name}' between the URDF's root and "
                              f"base_link '{base_link}' moves; the engine needs a fixed base")
        pose = transform(joint.origin) @ pose
        link = joint.parent
    return pose


def supports(plants):
    """Return whether the engine can run ``plants``: all but the 'stiction' friction model."""
    return plants.friction.friction_model != 'stiction'


def chain_arrays(model, plants):
    """
    Return the Chain of ``plants`` (urdf_plants.UrdfPlants) under the UrdfArm ``model``.

    Each plant's chain links carry their URDF mass and inertia times its mass_scale;
    its t_f are the URDF's joint origins and the plants' tool offset with the
    uncertain components replaced by its phi_J, as UrdfPlants.plant builds its URDF.
    """
    import yourdfpy
    from ..params.build import urdf_file
    friction = plants.friction
    if not supports(plants):
        raise ConfigError('friction_model', "the serial engine has no 'stiction' model; "
                          "use 'sign' or 'tanh' (or --engine pybullet)")
    # Each plant's F_s: drawn in the controller's Fs box, or the sim section's for all.
    coulomb = np.broadcast_to(friction.coulomb_friction, (len(plants), model.n)) \
        if plants.coulomb is None else plants.coulomb
    robot = yourdfpy.URDF.load(urdf_file(plants.urdf_path), load_meshes=False,
                               build_scene_graph=False, load_collision_meshes=False).robot
    layout = model.layout()
    count, n_frames = len(plants), len(model.link_names) + 1
    # The true translations: the URDF's joint origins, the plants' tool, then phi_J.
    trans = np.tile(layout['translations'], (count, 1, 1))
    trans[:, -1] = plants.tool_offset
    flat = trans.reshape(count, -1)
    flat[:, layout['uncertain']] = plants.phi_j[:, :layout['uncertain'].size]
    links = {link.name: link for link in robot.links}
    mass, com = np.zeros((count, n_frames)), np.zeros((count, n_frames, 3))
    inertia = np.zeros((count, n_frames, 3, 3))
    chain_links = set(model.link_names) | {model.base_link}
    scale = dict(zip(plants.links, plants.mass_scale.T))
    for f, name in enumerate(model.link_names, start=1):
        m, c, i = inertial(links[name])
        riding = riders(robot, name, chain_links)
        factor = scale.get(name, np.ones(count))
        for p in range(count):
            mass[p, f], com[p, f], inertia[p, f] = merge([(m * factor[p], c, i * factor[p]),
                                                          *riding])
    root = _root_pose(robot, model.base_link)
    rc = model.camera_rotation
    gravity = root[:3, :3].T @ np.array([0.0, 0.0, -plants.gravity])
    # PyBullet reads a <limit effort> of 0 as no limit (PyBulletArm.effort_limits).
    limits = np.where(model.effort_limits > 0, model.effort_limits, np.inf)
    smoothing = friction.friction_smoothing if friction.friction_model == 'tanh' else 0.0
    # PyBullet applies each joint's URDF damping as -d qdot, changeDynamics(jointDamping=0)
    # notwithstanding (measured: test_serial_compiled).
    joints = {joint.name: joint for joint in robot.joints}
    damping = [getattr(joints[name].dynamics, 'damping', None) or 0.0
               for name in model.joint_names]
    f = np.ascontiguousarray
    # The chain's structure is the law's Frames; the plants' own translations replace its zeros.
    return Chain(*frames(model)[:6], f(trans), mass, com, inertia,
                 gravity, f(coulomb, dtype=float),
                 f(friction.viscous_friction, dtype=float), np.array(damping, dtype=float),
                 float(smoothing), f(limits),
                 f(rc @ root[:3, :3]), f(rc @ root[:3, 3]))


# -- the compiled pieces (each on arrays its caller allocated) --------------------------

@numba.njit(inline='always')
def _inertia_times(bd, w0, w1, w2, u0, u1, u2):    # pragma: no cover (compiled)
    """Return I (w, u) = (I_O w + h x u, m u - h x w), bd = (m, h, I_O) as in _dynamics."""
    g0, g1, g2 = cross(bd[1], bd[2], bd[3], u0, u1, u2)
    k0, k1, k2 = cross(bd[1], bd[2], bd[3], w0, w1, w2)
    return (bd[4] * w0 + bd[7] * w1 + bd[8] * w2 + g0,
            bd[7] * w0 + bd[5] * w1 + bd[9] * w2 + g1,
            bd[8] * w0 + bd[9] * w1 + bd[6] * w2 + g2,
            bd[0] * u0 - k0, bd[0] * u1 - k1, bd[0] * u2 - k2)


@numba.njit(cache=True, fastmath=FASTMATH)
def _dynamics(ch, p, rot, pos, z, w, qdot, u, qddot, body, force, comp, mm):
    # pragma: no cover (compiled)
    """
    Solve M(q) qddot = u - C(q, qdot) qdot - G(q) (eq. 2) into qddot.

    Spatial vectors at the base origin: motion (omega, v_O), joint i's S_i =
    (z_i, w_i); a body's inertia (m, h = m c, I_O about the origin).  Forward,
    Newton-Euler with qddot = 0 and the base accelerating against gravity gives
    each body's force; backward, their sums give C qdot + G per joint, and the
    composite inertias the columns M[:, i] = S^T I_c,i S_i.  body (F, 10), force
    (F, 6), comp (n, 6) and mm (n, n) are scratch.  Its length and 13 arguments are
    the price of a step that allocates nothing: the spatial vectors are carried as
    scalars, and every array is scratch the kernel allocated once per plant.
    """
    n_c, n = ch.joint.shape[0], z.shape[0]
    om0 = om1 = om2 = v0 = v1 = v2 = 0.0        # velocity
    al0 = al1 = al2 = 0.0                       # acceleration, -gravity on the base
    a0, a1, a2 = -ch.gravity[0], -ch.gravity[1], -ch.gravity[2]
    for f in range(1, n_c + 1):
        m = ch.mass[p, f]
        # The body's centre of mass and inertia in base axes, then about the origin.
        cl, r = ch.com[p, f], rot[f]
        c0 = pos[f, 0] + (r[0, 0] * cl[0] + r[0, 1] * cl[1] + r[0, 2] * cl[2])
        c1 = pos[f, 1] + (r[1, 0] * cl[0] + r[1, 1] * cl[1] + r[1, 2] * cl[2])
        c2 = pos[f, 2] + (r[2, 0] * cl[0] + r[2, 1] * cl[1] + r[2, 2] * cl[2])
        ine = ch.inertia[p, f]
        t00 = r[0, 0] * ine[0, 0] + r[0, 1] * ine[1, 0] + r[0, 2] * ine[2, 0]
        t01 = r[0, 0] * ine[0, 1] + r[0, 1] * ine[1, 1] + r[0, 2] * ine[2, 1]
        t02 = r[0, 0] * ine[0, 2] + r[0, 1] * ine[1, 2] + r[0, 2] * ine[2, 2]
        t10 = r[1, 0] * ine[0, 0] + r[1, 1] * ine[1, 0] + r[1, 2] * ine[2, 0]
        t11 = r[1, 0] * ine[0, 1] + r[1, 1] * ine[1, 1] + r[1, 2] * ine[2, 1]
        t12 = r[1, 0] * ine[0, 2] + r[1, 1] * ine[1, 2] + r[1, 2] * ine[2, 2]
        t20 = r[2, 0] * ine[0, 0] + r[2, 1] * ine[1, 0] + r[2, 2] * ine[2, 0]
        t21 = r[2, 0] * ine[0, 1] + r[2, 1] * ine[1, 1] + r[2, 2] * ine[2, 1]
        t22 = r[2, 0] * ine[0, 2] + r[2, 1] * ine[1, 2] + r[2, 2] * ine[2, 2]
        cc = c0 * c0 + c1 * c1 + c2 * c2
        ixx = t00 * r[0, 0] + t01 * r[0, 1] + t02 * r[0, 2] + m * (cc - c0 * c0)
        iyy = t10 * r[1, 0] + t11 * r[1, 1] + t12 * r[1, 2] + m * (cc - c1 * c1)
        izz = t20 * r[2, 0] + t21 * r[2, 1] + t22 * r[2, 2] + m * (cc - c2 * c2)
        ixy = t00 * r[1, 0] + t01 * r[1, 1] + t02 * r[1, 2] - m * c0 * c1
        ixz = t00 * r[2, 0] + t01 * r[2, 1] + t02 * r[2, 2] - m * c0 * c2
        iyz = t10 * r[2, 0] + t11 * r[2, 1] + t12 * r[2, 2] - m * c1 * c2
        h0, h1, h2 = m * c0, m * c1, m * c2
        bd = body[f]
        bd[0], bd[1], bd[2], bd[3] = m, h0, h1, h2
        bd[4], bd[5], bd[6], bd[7], bd[8], bd[9] = ixx, iyy, izz, ixy, ixz, iyz
        i = ch.joint[f - 1]
        if i >= 0:                  # v += S_i qdot_i, then a += (v x S_i) qdot_i
            qd = qdot[i]
            om0 += z[i, 0] * qd
            om1 += z[i, 1] * qd
            om2 += z[i, 2] * qd
            v0 += w[i, 0] * qd
            v1 += w[i, 1] * qd
            v2 += w[i, 2] * qd
            x0, x1, x2 = cross(om0, om1, om2, z[i, 0], z[i, 1], z[i, 2])
            y0, y1, y2 = cross(om0, om1, om2, w[i, 0], w[i, 1], w[i, 2])
            s0, s1, s2 = cross(v0, v1, v2, z[i, 0], z[i, 1], z[i, 2])
            al0 += x0 * qd
            al1 += x1 * qd
            al2 += x2 * qd
            a0 += (y0 + s0) * qd
            a1 += (y1 + s1) * qd
            a2 += (y2 + s2) * qd
        # f = I a + v x* (I v).
        n0, n1, n2, l0, l1, l2 = _inertia_times(bd, om0, om1, om2, v0, v1, v2)
        fn0, fn1, fn2, ff0, ff1, ff2 = _inertia_times(bd, al0, al1, al2, a0, a1, a2)
        g0, g1, g2 = cross(om0, om1, om2, n0, n1, n2)
        fn0 += g0
        fn1 += g1
        fn2 += g2
        g0, g1, g2 = cross(v0, v1, v2, l0, l1, l2)
        fn0 += g0
        fn1 += g1
        fn2 += g2
        g0, g1, g2 = cross(om0, om1, om2, l0, l1, l2)
        fo = force[f]
        fo[0], fo[1], fo[2], fo[3], fo[4], fo[5] = fn0, fn1, fn2, ff0 + g0, ff1 + g1, ff2 + g2
    # Backward: the subtree's force and composite inertia at each joint.  The
    # composite sums into row 0, the fixed base's, which the forward pass leaves unused.
    fn0 = fn1 = fn2 = ff0 = ff1 = ff2 = 0.0
    composite = body[0]
    composite[:] = 0.0
    for f in range(n_c, 0, -1):
        fo, bd = force[f], body[f]
        fn0 += fo[0]
        fn1 += fo[1]
        fn2 += fo[2]
        ff0 += fo[3]
        ff1 += fo[4]
        ff2 += fo[5]
        for k in range(10):
            composite[k] += bd[k]
        i = ch.joint[f - 1]
        if i >= 0:
            zz0, zz1, zz2, ww0, ww1, ww2 = z[i, 0], z[i, 1], z[i, 2], w[i, 0], w[i, 1], w[i, 2]
            qddot[i] = u[i] - (zz0 * fn0 + zz1 * fn1 + zz2 * fn2 + ww0 * ff0 + ww1 * ff1
                               + ww2 * ff2)
            cp = comp[i]
            cp[0], cp[1], cp[2], cp[3], cp[4], cp[5] = _inertia_times(
                composite, zz0, zz1, zz2, ww0, ww1, ww2)
    for i in range(n):              # the lower triangle, M[r, i] = S_i . I_c,r S_r for r >= i
        for r in range(i, n):
            cp = comp[r]
            mm[r, i] = z[i, 0] * cp[0] + z[i, 1] * cp[1] + z[i, 2] * cp[2] \
                + w[i, 0] * cp[3] + w[i, 1] * cp[4] + w[i, 2] * cp[5]
    # Cholesky M = L L^T in place (lower), then the two triangular solves.
    for j in range(n):
        d = mm[j, j]
        for k in range(j):
            d -= mm[j, k] * mm[j, k]
        d = np.sqrt(d)
        mm[j, j] = d
        for r in range(j + 1, n):
            s = mm[r, j]
            for k in range(j):
                s -= mm[r, k] * mm[j, k]
            mm[r, j] = s / d
    for r in range(n):
        s = qddot[r]
        for k in range(r):
            s -= mm[r, k] * qddot[k]
        qddot[r] = s / mm[r, r]
    for r in range(n - 1, -1, -1):
        s = qddot[r]
        for k in range(r + 1, n):
            s -= mm[k, r] * qddot[k]
        qddot[r] = s / mm[r, r]


@numba.njit(cache=True, fastmath=FASTMATH)
def _applied(ch, p, tau, qdot, u):   # pragma: no cover (compiled)
    """Set u to tau saturated at the effort limits, minus F_s sgn(qdot) + F_v qdot + d qdot."""
    for i in range(tau.shape[0]):
        lim = ch.limits[i]
        sgn = tanh(qdot[i] / ch.smoothing) if ch.smoothing > 0.0 else np.sign(qdot[i])
        u[i] = (clip(tau[i], -lim, lim) - (ch.coulomb[p, i] * sgn + ch.viscous[i] * qdot[i])) \
            - ch.damping[i] * qdot[i]


@numba.njit(cache=True, fastmath=FASTMATH)
def _advance(q, qdot, qddot, sin, cos, dt, k):   # pragma: no cover (compiled)
    """Take PyBullet's semi-implicit Euler step; sin q and cos q turned along (engine._turn)."""
    for i in range(q.shape[0]):
        qdot[i] += dt * qddot[i]
        d = dt * qdot[i]
        q[i] += d
        if k % RESYNC == RESYNC - 1 or not abs(d) < 0.1:
            sin[i], cos[i] = np.sin(q[i]), np.cos(q[i])
        else:
            sin[i], cos[i] = turn(sin[i], cos[i], d)


@numba.njit(cache=True, fastmath=FASTMATH)
def _finite(values):   # pragma: no cover (compiled)
    for v in values:
        if not np.isfinite(v):
            return False
    return True


class _Scratch(NamedTuple):
    rot: np.ndarray
    pos: np.ndarray
    z: np.ndarray
    w: np.ndarray
    body: np.ndarray
    force: np.ndarray
    comp: np.ndarray
    mm: np.ndarray
    u: np.ndarray
    qddot: np.ndarray


@numba.njit(cache=True)
def _scratch(n_c, n):   # pragma: no cover (compiled)
    rot = np.zeros((n_c + 1, 3, 3))
    rot[0, 0, 0] = rot[0, 1, 1] = rot[0, 2, 2] = 1.0
    return _Scratch(rot, np.zeros((n_c + 2, 3)), np.zeros((n, 3)),
                    np.zeros((n, 3)), np.zeros((n_c + 1, 10)), np.zeros((n_c + 1, 6)),
                    np.zeros((n, 6)), np.zeros((n, n)), np.zeros(n), np.zeros(n))


@numba.njit(parallel=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def _kernel(ch, lw, xd, q0, phi0, phij0, dt, steps, tol):   # pragma: no cover (compiled)
    """
    Run each plant's closed loop (the module); return the arrays of a BatchResult.

    Nine arguments: numba takes arrays and NamedTuples of arrays, not the Draw.
    """
    count, n = q0.shape
    p, p2, n_c = phi0.shape[1], phij0.shape[1], ch.joint.shape[0]
    final = np.empty(count)
    last_above = np.full(count, -1, dtype=np.int64)
    peak_abs = np.zeros((count, n))
    finite = np.ones(count, dtype=np.bool_)
    phi_out, phij_out = phi0.copy(), phij0.copy()
    tol2 = tol * tol
    for pl in numba.prange(count):
        sc = _scratch(n_c, n)
        q, qdot, tau = q0[pl].copy(), np.zeros(n), np.zeros(n)
        sin, cos = np.sin(q), np.cos(q)
        phi, phij = phi_out[pl], phij_out[pl]
        # The law's scratch shares the plant's R_f and z_i: the law needs no frames of its own.
        wk = Work(np.zeros(lw.y_terms.shape[0]), np.zeros((n, p2)), np.zeros(n), np.zeros(p),
                  np.zeros(n), np.zeros((n, 3)), sc.rot, sc.pos, sc.z, sc.w, sin, cos,
                  np.zeros(3), np.zeros(3))
        x = wk.x
        err2, last, ok = np.inf, -1, True
        for k in range(steps):
            kinematics(ch, pl, sin, cos, sc.rot, sc.pos)
            axes(ch, sc.rot, sc.pos, sc.z, sc.w)
            tip = sc.pos[n_c + 1]
            for a in range(3):
                x[a] = ch.measure[a, 0] * tip[0] + ch.measure[a, 1] * tip[1] \
                    + ch.measure[a, 2] * tip[2] + ch.offset[a]
            err2 = law(lw, wk, xd[pl], qdot, phi, phij, 0.0 if k == 0 else dt, tau)
            if err2 >= tol2:
                last = k
            for i in range(n):
                peak_abs[pl, i] = peak(peak_abs[pl, i], abs(tau[i]))
            if not (np.isfinite(err2) and _finite(tau)):
                ok = False
                break
            _applied(ch, pl, tau, qdot, sc.u)
            _dynamics(ch, pl, sc.rot, sc.pos, sc.z, sc.w, qdot, sc.u, sc.qddot, sc.body,
                      sc.force, sc.comp, sc.mm)
            _advance(q, qdot, sc.qddot, sin, cos, dt, k)
            if not (_finite(q) and _finite(qdot)):
                ok = False
                break
        final[pl] = np.sqrt(err2)
        last_above[pl] = last
        finite[pl] = ok
    return final, last_above, peak_abs, finite, phi_out, phij_out


@numba.njit(parallel=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def _plant_kernel(ch, q0, qdot0, torques, dt):   # pragma: no cover (compiled)
    count, steps, n = torques.shape
    n_c = ch.joint.shape[0]
    q_out, qdot_out = np.empty((count, steps + 1, n)), np.empty((count, steps + 1, n))
    for pl in numba.prange(count):
        sc = _scratch(n_c, n)
        q, qdot = q0[pl].copy(), qdot0[pl].copy()
        sin, cos = np.sin(q), np.cos(q)
        q_out[pl, 0], qdot_out[pl, 0] = q, qdot
        for k in range(steps):
            kinematics(ch, pl, sin, cos, sc.rot, sc.pos)
            axes(ch, sc.rot, sc.pos, sc.z, sc.w)
            _applied(ch, pl, torques[pl, k], qdot, sc.u)
            _dynamics(ch, pl, sc.rot, sc.pos, sc.z, sc.w, qdot, sc.u, sc.qddot, sc.body,
                      sc.force, sc.comp, sc.mm)
            _advance(q, qdot, sc.qddot, sin, cos, dt, k)
            q_out[pl, k + 1], qdot_out[pl, k + 1] = q, qdot
    return q_out, qdot_out


# -- entry points -------------------------------------------------------------------------

def run_chunk(config, draw, dt, steps):
    """
    Run the Draw ``draw`` (UrdfPlants) under ``config`` for ``steps`` samples.

    Returns its BatchResult.

    A plant whose error, torque or state turns non-finite is marked so and
    stopped there, its figures frozen at that sample (it never counts as settled).
    Each plant is independent of the others: the result does not depend on the split.
    """
    ch, lw = chain_arrays(config.model, draw.plants), law_arrays(config)
    f = np.ascontiguousarray
    xd = f(np.broadcast_to(config.setpoint, (len(draw), 3)), dtype=float)
    final, last, peak, finite, phi, phij = _kernel(
        ch, lw, xd, f(draw.q0, dtype=float), f(draw.estimates.phi_hat, dtype=float),
        f(draw.estimates.phi_j_hat, dtype=float), float(dt), int(steps), TOLERANCE)
    return BatchResult(final, last, peak, finite, Estimates(phi, phij))


def simulate(chain, q0, qdot0, torques, dt):
    """
    Return (q, qdot), each (N, K + 1, n): the plants of ``chain`` driven by ``torques`` (N, K, n).

    ``chain`` is chain_arrays(model, plants): the engine's plant alone (saturation,
    friction, damping, eq. 2, the semi-implicit step), as the sim node's PyBullet arm
    is driven by the efforts it receives.
    """
    f = np.ascontiguousarray
    return _plant_kernel(chain, f(q0, dtype=float), f(qdot0, dtype=float),
                         f(torques, dtype=float), float(dt))


def _tiny():
    """Return (Chain, Law) of a one-joint arm: the kernels' argument types, for warm_up."""
    one, eye = np.ones(1), np.eye(3)[None]
    k = np.array([[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    trans = np.zeros((1, 2, 3))
    trans[0, 1, 0] = 1.0
    idx = np.zeros(1, dtype=np.int64)
    ch = Chain(idx, eye.copy(), k, k @ k, np.array([[0.0, 0.0, 1.0]]), idx + 1, trans,
               np.array([[0.0, 1.0]]), np.zeros((1, 2, 3)), np.tile(0.1 * np.eye(3), (1, 2, 1, 1)),
               np.array([0.0, -9.81, 0.0]), one[None], one, one, 0.0, one * np.inf, np.eye(3),
               np.zeros(3))
    terms = np.array([[0, 1, 0, 0]])
    lw = Law(terms, one.copy(), terms.copy(), 9.81, np.array([0.0, 0.0, 1.0]), True, np.eye(3),
             np.ones(3), one.copy(), 1.0,
             np.ones(2), one.copy(), -np.ones(2), np.ones(2), one * 0.5, one * 2.0, 0.0)
    return ch, lw


_WARM = {}


def warm_up():
    """Compile (or load from the cache) both kernels once per process; return the seconds."""
    if 'seconds' not in _WARM:
        start = time.perf_counter()
        ch, lw = _tiny()
        _kernel(ch, lw, np.zeros((1, 3)), np.zeros((1, 1)), np.zeros((1, 2)), np.ones((1, 1)),
                1e-3, 2, TOLERANCE)
        _plant_kernel(ch, np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 2, 1)), 1e-3)
        _WARM['seconds'] = time.perf_counter() - start
    return _WARM['seconds']
