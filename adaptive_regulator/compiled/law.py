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
The law (11) with the adaptation (14)-(16), compiled once for every model.

One sample step, equal to core/regulator.py's ``step`` to rounding (test_compiled_law).
Every model here is a serial revolute chain whose regressors are sums of terms over
its frame rotations R_f(q) and joint axes z_i (docs/design.md, "Where the regressors
come from"):

- Y_J(q, xi)[i, k] = sum w (R_c^T xi) . (z_i x R_f e_j) over the terms (i, f, j, k, w)
  (Property 6), xi = Tanh(e) and Kp Tanh(e);
- Y[i, b] = g (u x z_i) . R_f e_j over the terms (i, f, j, b), u the unit vector up, then
  diag sgn(qdot) (or tanh(qdot / v_s)) where phi ends with static friction (eq. 6);
- Omega_o = -Gamma0 Y^T (qdot + eps Jhat^T Tanh(e)) and Omega_1 = Gamma1 Y_J(q, Kp Tanh(e))^T
  qdot (eq. 15, signs of docs/design.md), one Euler step of dt clipped into the boxes
  (eq. 14, corrected 16), then tau = Y phi_hat - Y_J(q, Kp Tanh(e)) phi_J_hat - Kv Tanh(qdot)
  (eq. 11, 13) at the new estimates.

A planar arm (``two_link``, ``planar``, the rotated planar arm) is the chain of z axes with
phi_J's terms on the links' x (a_j, L_j) and y (b_j) axes and gravity along -y; a URDF arm
(``urdf``) is UrdfArm's chain, gravity along -z of its base.  The task space is padded to
three components (a planar arm's third error is 0).  The controller node runs ``Regulator``;
the batch engines call ``law`` on the frames their plants computed.
"""

import time
from typing import NamedTuple

import numba
import numpy as np

from .scalar import clip, cross, FASTMATH, tanh
from ..core.models import PlanarArm, RotatedPlanarArm
from ..core.regulator import Estimates, RegulatorConfig
from ..core.urdf_model import UrdfArm


class Law(NamedTuple):
    """A RegulatorConfig as the compiled law's arrays: the regressors' terms, gains and boxes."""

    y_j_terms: np.ndarray       # (T, 4) int: i, f, j, k
    y_j_weights: np.ndarray     # (T,)
    y_terms: np.ndarray         # (G, 4) int: i, f, j, b
    g: float                    # the model's gravity [m/s^2]
    up: np.ndarray              # (3,) the unit vector against gravity, in the base frame
    friction: bool              # phi ends with Fs: Y ends with diag sgn(qdot)
    camera: np.ndarray          # (3, 3) R_c
    kp: np.ndarray              # (3,) Kp, 0 beyond the task dimension
    kv: np.ndarray
    epsilon: float
    gamma0: np.ndarray
    gamma1: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    lower_j: np.ndarray
    upper_j: np.ndarray
    v_s: float


class Frames(NamedTuple):
    """
    How R_f(q) and z_i follow from q: R = origin_rot + sin q k1 + (1 - cos q) k2 per joint.

    joint (N,) is the revolute joint of chain joint c (-1: fixed); axes (n, 3) and child (n,)
    give each joint's axis in its child frame.
    """

    joint: np.ndarray
    origin_rot: np.ndarray
    origin_k1: np.ndarray
    origin_k2: np.ndarray
    axes: np.ndarray
    child: np.ndarray
    trans: np.ndarray           # (1, N + 1, 3) zeros: the law needs no positions


class Work(NamedTuple):
    """The scratch of one plant's step, allocated once so that a step allocates nothing."""

    y: np.ndarray               # (G,) the values of Y's gravity terms
    yjk: np.ndarray             # (n, p2) Y_J(q, Kp Tanh(e))
    jt: np.ndarray              # (n,) Jhat^T Tanh(e)
    omega: np.ndarray           # (p,)
    sgn: np.ndarray             # (n,)
    uz: np.ndarray              # (n, 3) u x z_i, for the gravity terms
    rot: np.ndarray             # (N + 1, 3, 3) R_f
    pos: np.ndarray             # (N + 2, 3) p_f and the tool point (unused by the law)
    z: np.ndarray               # (n, 3) z_i
    w: np.ndarray               # (n, 3) p_child x z_i (unused by the law)
    sin: np.ndarray             # (n,)
    cos: np.ndarray
    x: np.ndarray               # (3,) the measured x, padded
    e: np.ndarray               # (3,) e = x - x_d, padded


def _planar_terms(model):
    """Return the Y_J terms, their weights and the Y terms of a PlanarArm (or rotated one)."""
    n = model.n
    y_j = [(i, j + 1, 0, j) for i in range(n) for j in range(i, n)]
    if isinstance(model, RotatedPlanarArm):
        y_j += [(i, j + 1, 1, n + j) for i in range(n) for j in range(i, n)]
    y = [(i, j + 1, 0, j) for i in range(n) for j in range(i, n)] if model.gravity else []
    return y_j, np.ones(len(y_j)), y, np.array([0.0, 1.0, 0.0])


def _urdf_terms(model):
    """Return the Y_J terms, their weights and the Y terms of a UrdfArm (its layout)."""
    layout = model.layout()
    j_used, weights, g_used = layout['j_used'], layout['j_weights'], layout['g_used']
    y_j, w = [], []
    for i, u in zip(*np.nonzero(layout['j_mask'])):
        for k in np.flatnonzero(weights[u]):
            y_j.append((i, j_used[u] // 3, j_used[u] % 3, k))
            w.append(weights[u, k])
    y = [(i, g_used[b] // 3, g_used[b] % 3, b) for i, b in zip(*np.nonzero(layout['g_mask']))]
    return y_j, np.array(w, dtype=float), y, np.array([0.0, 0.0, 1.0])


def law_arrays(config: RegulatorConfig) -> Law:
    """Return the Law of ``config``: a planar model's or a UrdfArm's."""
    model = config.model
    if isinstance(model, UrdfArm):
        y_j, weights, y, up = _urdf_terms(model)
        camera, friction = model.camera_rotation, model.friction
    elif isinstance(model, PlanarArm):
        y_j, weights, y, up = _planar_terms(model)
        camera, friction = np.eye(3), True
    else:
        raise TypeError(f'no compiled law for {type(model).__name__}')
    kp = np.zeros(3)
    kp[:model.m] = config.kp
    f = np.ascontiguousarray
    return Law(np.array(y_j, dtype=np.int64).reshape(-1, 4), f(weights, dtype=float),
               np.array(y, dtype=np.int64).reshape(-1, 4), float(model.gravity), up,
               bool(friction), f(camera, dtype=float), kp, f(config.kv), float(config.epsilon),
               f(config.gamma_dynamic), f(config.gamma_kinematic), f(config.phi_box.lower),
               f(config.phi_box.upper), f(config.phi_j_box.lower), f(config.phi_j_box.upper),
               float(config.sign_smoothing))


def frames(model) -> Frames:
    """Return the Frames of ``model``: UrdfArm's chain, or a planar arm's chain of z axes."""
    if isinstance(model, UrdfArm):
        layout = model.layout()
        f = np.ascontiguousarray
        return Frames(f(layout['joint'], dtype=np.int64), f(layout['origin_rot']),
                      f(layout['origin_k1']), f(layout['origin_k2']), f(layout['axes']),
                      f(layout['child_frame'], dtype=np.int64),
                      np.zeros((1, layout['joint'].size + 1, 3)))
    n = model.n
    k1 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])   # [e_z]x
    return Frames(np.arange(n, dtype=np.int64), np.tile(np.eye(3), (n, 1, 1)),
                  np.tile(k1, (n, 1, 1)), np.tile(k1 @ k1, (n, 1, 1)),
                  np.tile([0.0, 0.0, 1.0], (n, 1)), np.arange(1, n + 1, dtype=np.int64),
                  np.zeros((1, n + 1, 3)))


def work(lw: Law, fr: Frames) -> Work:
    """Return the scratch of one plant under ``lw`` on the chain ``fr``."""
    return make_work(fr.joint.shape[0], fr.axes.shape[0], lw.y_terms.shape[0],
                     lw.gamma0.shape[0], lw.gamma1.shape[0])


# -- compiled --------------------------------------------------------------------------

@numba.njit(cache=True, fastmath=FASTMATH)
def kinematics(ch, p, sin, cos, rot, pos):   # pragma: no cover (compiled)
    """Set R_f (rot[f]) and p_f (pos[f]) of frames 0..N and the tool point pos[N + 1] (eq. 3)."""
    joint, trans, o, k1, k2 = ch.joint, ch.trans, ch.origin_rot, ch.origin_k1, ch.origin_k2
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    p0 = p1 = p2 = 0.0
    n_c = joint.shape[0]
    for c in range(n_c + 1):
        t0, t1, t2 = trans[p, c, 0], trans[p, c, 1], trans[p, c, 2]
        p0 += r00 * t0 + r01 * t1 + r02 * t2
        p1 += r10 * t0 + r11 * t1 + r12 * t2
        p2 += r20 * t0 + r21 * t1 + r22 * t2
        pos[c + 1, 0], pos[c + 1, 1], pos[c + 1, 2] = p0, p1, p2
        if c == n_c:
            break
        i = joint[c]
        s, v = (sin[i], 1.0 - cos[i]) if i >= 0 else (0.0, 0.0)
        l00 = o[c, 0, 0] + s * k1[c, 0, 0] + v * k2[c, 0, 0]
        l01 = o[c, 0, 1] + s * k1[c, 0, 1] + v * k2[c, 0, 1]
        l02 = o[c, 0, 2] + s * k1[c, 0, 2] + v * k2[c, 0, 2]
        l10 = o[c, 1, 0] + s * k1[c, 1, 0] + v * k2[c, 1, 0]
        l11 = o[c, 1, 1] + s * k1[c, 1, 1] + v * k2[c, 1, 1]
        l12 = o[c, 1, 2] + s * k1[c, 1, 2] + v * k2[c, 1, 2]
        l20 = o[c, 2, 0] + s * k1[c, 2, 0] + v * k2[c, 2, 0]
        l21 = o[c, 2, 1] + s * k1[c, 2, 1] + v * k2[c, 2, 1]
        l22 = o[c, 2, 2] + s * k1[c, 2, 2] + v * k2[c, 2, 2]
        r00, r01, r02 = (r00 * l00 + r01 * l10 + r02 * l20, r00 * l01 + r01 * l11 + r02 * l21,
                         r00 * l02 + r01 * l12 + r02 * l22)
        r10, r11, r12 = (r10 * l00 + r11 * l10 + r12 * l20, r10 * l01 + r11 * l11 + r12 * l21,
                         r10 * l02 + r11 * l12 + r12 * l22)
        r20, r21, r22 = (r20 * l00 + r21 * l10 + r22 * l20, r20 * l01 + r21 * l11 + r22 * l21,
                         r20 * l02 + r21 * l12 + r22 * l22)
        rc = rot[c + 1]
        rc[0, 0], rc[0, 1], rc[0, 2] = r00, r01, r02
        rc[1, 0], rc[1, 1], rc[1, 2] = r10, r11, r12
        rc[2, 0], rc[2, 1], rc[2, 2] = r20, r21, r22


@numba.njit(cache=True, fastmath=FASTMATH)
def axes(ch, rot, pos, z, w):   # pragma: no cover (compiled)
    """Set z_i = R_child a_i and w_i = p_child x z_i: the motion of joint i, S_i = (z_i, w_i)."""
    for i in range(ch.axes.shape[0]):
        f = ch.child[i]
        for a in range(3):
            z[i, a] = rot[f, a, 0] * ch.axes[i, 0] + rot[f, a, 1] * ch.axes[i, 1] \
                + rot[f, a, 2] * ch.axes[i, 2]
        o = pos[f]
        w[i, 0] = o[1] * z[i, 2] - o[2] * z[i, 1]
        w[i, 1] = o[2] * z[i, 0] - o[0] * z[i, 2]
        w[i, 2] = o[0] * z[i, 1] - o[1] * z[i, 0]


@numba.njit(cache=True)
def make_work(n_c, n, g, p, p2):   # pragma: no cover (compiled)
    """Return the Work of a chain of n_c joints (n revolute), g gravity terms, p and p2."""
    rot = np.zeros((n_c + 1, 3, 3))
    rot[0, 0, 0] = rot[0, 1, 1] = rot[0, 2, 2] = 1.0
    return Work(np.zeros(g), np.zeros((n, p2)), np.zeros(n), np.zeros(p), np.zeros(n),
                np.zeros((n, 3)), rot, np.zeros((n_c + 2, 3)), np.zeros((n, 3)),
                np.zeros((n, 3)), np.zeros(n), np.zeros(n), np.zeros(3), np.zeros(3))


@numba.njit(cache=True, fastmath=FASTMATH)
def law(lw, wk, xd, qdot, phi, phij, h, tau):   # pragma: no cover (compiled)
    """
    Adapt phi and phij over h in place (eq. 14-16), set tau (eq. 11); return |e|^2.

    wk.rot and wk.z hold R_f(q) and z_i, wk.x the measured x; wk.e gets e = x - x_d.
    """
    rot, z, x = wk.rot, wk.z, wk.x
    y, yjk, jt, omega, sgn = wk.y, wk.yjk, wk.jt, wk.omega, wk.sgn
    n, p, p2 = z.shape[0], phi.shape[0], phij.shape[0]
    e0, e1, e2 = x[0] - xd[0], x[1] - xd[1], x[2] - xd[2]
    wk.e[0], wk.e[1], wk.e[2] = e0, e1, e2
    t0, t1, t2 = tanh(e0), tanh(e1), tanh(e2)
    k0, k1, k2 = lw.kp[0] * t0, lw.kp[1] * t1, lw.kp[2] * t2
    rc = lw.camera                  # xi @ R_c = R_c^T xi
    tb0 = t0 * rc[0, 0] + t1 * rc[1, 0] + t2 * rc[2, 0]
    tb1 = t0 * rc[0, 1] + t1 * rc[1, 1] + t2 * rc[2, 1]
    tb2 = t0 * rc[0, 2] + t1 * rc[1, 2] + t2 * rc[2, 2]
    kb0 = k0 * rc[0, 0] + k1 * rc[1, 0] + k2 * rc[2, 0]
    kb1 = k0 * rc[0, 1] + k1 * rc[1, 1] + k2 * rc[2, 1]
    kb2 = k0 * rc[0, 2] + k1 * rc[1, 2] + k2 * rc[2, 2]
    jt[:] = 0.0
    yjk[:, :] = 0.0
    terms, weights = lw.y_j_terms, lw.y_j_weights
    for t in range(terms.shape[0]):     # Y_J: (xi' x z_i) . R_f e_j = xi' . (z_i x R_f e_j)
        i, f, j, k = terms[t, 0], terms[t, 1], terms[t, 2], terms[t, 3]
        c0, c1, c2 = cross(z[i, 0], z[i, 1], z[i, 2], rot[f, 0, j], rot[f, 1, j], rot[f, 2, j])
        wt = weights[t]
        jt[i] += (wt * phij[k]) * (tb0 * c0 + tb1 * c1 + tb2 * c2)
        yjk[i, k] += wt * (kb0 * c0 + kb1 * c1 + kb2 * c2)
    terms, u, uz = lw.y_terms, lw.up, wk.uz
    if terms.shape[0]:
        for i in range(n):
            uz[i, 0], uz[i, 1], uz[i, 2] = cross(u[0], u[1], u[2], z[i, 0], z[i, 1], z[i, 2])
    for t in range(terms.shape[0]):     # Y: g (u x z_i) . R_f e_j
        i, f, j = terms[t, 0], terms[t, 1], terms[t, 2]
        y[t] = lw.g * (uz[i, 0] * rot[f, 0, j] + uz[i, 1] * rot[f, 1, j]
                       + uz[i, 2] * rot[f, 2, j])
    # Eq. (15) at the current estimates, with s = qdot + eps Jhat^T Tanh(e).
    omega[:] = 0.0
    for t in range(terms.shape[0]):
        i = terms[t, 0]
        omega[terms[t, 3]] += y[t] * (qdot[i] + lw.epsilon * jt[i])
    n_g = p - n if lw.friction else p
    if lw.friction:
        for i in range(n):
            sgn[i] = tanh(qdot[i] / lw.v_s) if lw.v_s > 0.0 else np.sign(qdot[i])
            omega[n_g + i] = sgn[i] * (qdot[i] + lw.epsilon * jt[i])
    for b in range(p):
        phi[b] = clip(phi[b] + h * (-lw.gamma0[b] * omega[b]), lw.lower[b], lw.upper[b])
    for k in range(p2):
        acc = 0.0
        for i in range(n):
            acc += yjk[i, k] * qdot[i]
        phij[k] = clip(phij[k] + h * (lw.gamma1[k] * acc), lw.lower_j[k], lw.upper_j[k])
    for i in range(n):              # eq. (11)
        acc = 0.0
        for k in range(p2):
            acc += yjk[i, k] * phij[k]
        tau[i] = -acc - lw.kv[i] * tanh(qdot[i])
        if lw.friction:
            tau[i] += sgn[i] * phi[n_g + i]
    for t in range(terms.shape[0]):
        tau[terms[t, 0]] += y[t] * phi[terms[t, 3]]
    return e0 * e0 + e1 * e1 + e2 * e2


@numba.njit(cache=True, fastmath=FASTMATH)
def sample(lw, fr, wk, q, qdot, x, xd, phi, phij, h, tau):   # pragma: no cover (compiled)
    """One controller sample: R_f(q) and z_i from q, then ``law``; returns |e|^2."""
    for i in range(q.shape[0]):
        wk.sin[i], wk.cos[i] = np.sin(q[i]), np.cos(q[i])
    kinematics(fr, 0, wk.sin, wk.cos, wk.rot, wk.pos)
    axes(fr, wk.rot, wk.pos, wk.z, wk.w)
    for a in range(x.shape[0]):
        wk.x[a] = x[a]
    return law(lw, wk, xd, qdot, phi, phij, h, tau)


class Regulator:
    """
    The compiled twin of core.regulator.DixonRegulator: one ``step`` per measurement.

    ``config`` may be replaced (a parameter update); the estimates are carried on, and
    may be replaced too.
    """

    def __init__(self, config: RegulatorConfig, estimates: Estimates):
        self._phi = np.array(estimates.phi_hat, dtype=float)
        self._phij = np.array(estimates.phi_j_hat, dtype=float)
        self._tau = np.zeros(config.model.n)
        self.config = config
        # The compiled entry point of these argument types, looked up once: numba's dispatch
        # by type would cost more than the law itself (docs/performance.md).
        self._sample = sample.compile(tuple(numba.typeof(a) for a in (
            self._law, self._frames, self._work, self._tau, self._tau, self._xd, self._xd,
            self._phi, self._phij, 0.0, self._tau)))

    @property
    def config(self) -> RegulatorConfig:
        """Return the configuration the law runs with."""
        return self._config

    @config.setter
    def config(self, config: RegulatorConfig) -> None:
        self._config, self._law = config, law_arrays(config)
        self._frames = frames(config.model)
        self._work = work(self._law, self._frames)
        self._xd = np.zeros(3)
        self._xd[:config.model.m] = config.setpoint

    @property
    def estimates(self) -> Estimates:
        """Return the current estimates: views of the arrays the law updates (copy to keep)."""
        return Estimates(self._phi, self._phij)

    @estimates.setter
    def estimates(self, estimates: Estimates) -> None:
        self._phi = np.array(estimates.phi_hat, dtype=float)
        self._phij = np.array(estimates.phi_j_hat, dtype=float)

    def step(self, q: np.ndarray, qdot: np.ndarray, x: np.ndarray,
             dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Adapt over the elapsed dt at this sample, then return (tau, e), fresh arrays."""
        f = np.ascontiguousarray
        self._sample(self._law, self._frames, self._work, f(q, dtype=float),
                     f(qdot, dtype=float), f(x, dtype=float), self._xd, self._phi, self._phij,
                     float(dt), self._tau)
        return self._tau.copy(), self._work.e[:self._config.model.m].copy()


_WARM = {}


def warm_up() -> float:
    """Compile (or load from numba's cache) the law once per process; return the seconds."""
    if 'seconds' not in _WARM:
        from ..core.models import TwoLinkArm
        start = time.perf_counter()
        one = np.ones(2)
        config, est = RegulatorConfig.create(
            TwoLinkArm(), setpoint=[1.0, 0.5], kp=one, kv=one, epsilon=1.0, gamma_dynamic=one,
            gamma_kinematic=one, phi_initial=one, phi_lower=0 * one, phi_upper=2 * one,
            phi_j_initial=one, phi_j_lower=0.5 * one, phi_j_upper=2 * one)
        Regulator(config, est).step(np.zeros(2), np.zeros(2), np.ones(2), 0.0)
        _WARM['seconds'] = time.perf_counter() - start
    return _WARM['seconds']
