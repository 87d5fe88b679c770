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
A compiled (numba) batch engine for the Monte-Carlo loop of the planar two-link arm.

The readable definition of the law is core/regulator.py; this is the same
loop written out per plant and per component so that numba can compile it
(docs/performance.md, "Compiled Monte-Carlo engine").  The kernel works in the
phi_J layout of RotatedPlanarArm, phi_J = [a1, a2, b1, b2]; the 'two_link'
model (phi_J = [L1, L2]) is its case b = 0, run with the b terms skipped.
Per sample k, as loop.closed_loop does with regulator.step and
TwoLinkBatch.step:

- x = sum_j [a_j cos s_j - b_j sin s_j, a_j sin s_j + b_j cos s_j] with the
  plant's true phi_J, e = x - x_d (eq. 3, 10; x_d may differ per plant);
- Y = diag(sgn(qdot)) or diag(tanh(qdot / v_s)) (eq. 6 with phi = [Fs1, Fs2]);
  Y_J(q, xi) = [[ra1, ra12, rb1, rb12], [0, ra12, 0, rb12]] with
  ra = c xi2 - s xi1 and rb = -c xi1 - s xi2 at s_1 = q1 and s_12 = q1 + q2
  (eq. 50 and RotatedPlanarArm.Y_J), with xi = Tanh(e) and xi = Kp Tanh(e);
- Omega_o = -Gamma0 Y^T (qdot + eps Jhat^T Tanh(e)), Omega_1 = Gamma1
  Y_J(q, Kp Tanh(e))^T qdot (eq. 15, signs of docs/design.md), one Euler step
  of dt clipped into the boxes (eq. 14, corrected 16; dt = 0 at k = 0);
- tau = Y phi_hat - Y_J(q, Kp Tanh(e)) phi_J_hat - Kv Tanh(qdot) (eq. 11, 13)
  with the updated estimates;
- the plant of eq. (2): M(q) qddot + C(q, qdot) qdot + F_s sgn(qdot) = tau,
  semi-implicit Euler (TwoLinkBatch).

Plants run in parallel (numba prange over plants, all steps of a plant in
registers).  sin and cos of q are carried from step to step and turned by the
step's angle dt qdot (``scalar.turn``), with libm every RESYNC steps.  The JIT
compile is paid once per process (``warm_up``), and the compiled code is
cached on disk (numba cache=True), so later processes only load it;
test_engine checks the engine against the regulator.step path.
"""

import time

import numba
import numpy as np

from .convergence import TOLERANCE
from .draws import BatchResult
from ..compiled.scalar import clip, FASTMATH, peak, RESYNC, tanh, turn
from ..core.regulator import Estimates


BLOCK = 8               # plants stepped in lockstep per thread: independent chains overlap
PIECE = 64              # plants per piece handed to a worker, at most (simulate.py)


@numba.njit(parallel=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def _kernel(kin, coef, fs, phi0, phij0, q0, xd, kp, kv, eps, g0, g1,
            lo, hi, loj, hij, v_s, dt, steps, tol, rotated):   # pragma: no cover (compiled)
    """
    Run every plant for ``steps`` samples; return the per-plant figures and estimates.

    One function of 21 flat arguments by design: numba keeps a block's state in
    registers only inside one loop nest, and the module docstring gives the loop.
    """
    n = kin.shape[0]
    final = np.empty(n)
    last_above = np.full(n, -1, dtype=np.int64)
    peak_abs = np.zeros((n, 2))
    finite = np.ones(n, dtype=np.bool_)
    phi_out = np.empty((n, 2))
    phij_out = np.empty((n, 4))
    tol2 = tol * tol
    blocks = (n + BLOCK - 1) // BLOCK
    for blk in numba.prange(blocks):
        first = blk * BLOCK
        count = min(BLOCK, n - first)
        # State of the block's plants: q1 q2 w1 w2 | f1 f2 h1 h2 | p1 p2 | e2sum | hb1 hb2
        # | sin q1, cos q1, sin q2, cos q2
        st = np.zeros((BLOCK, 17))
        last = np.full(BLOCK, -1, dtype=np.int64)
        ok = np.ones(BLOCK, dtype=np.bool_)
        for j in range(count):
            i = first + j
            st[j, 0], st[j, 1] = q0[i, 0], q0[i, 1]
            st[j, 13], st[j, 14] = np.sin(q0[i, 0]), np.cos(q0[i, 0])
            st[j, 15], st[j, 16] = np.sin(q0[i, 1]), np.cos(q0[i, 1])
            st[j, 4], st[j, 5] = phi0[i, 0], phi0[i, 1]
            st[j, 6], st[j, 7] = phij0[i, 0], phij0[i, 1]
            st[j, 11], st[j, 12] = phij0[i, 2], phij0[i, 3]
        for k in range(steps):
            h = 0.0 if k == 0 else dt
            for j in range(count):
                i = first + j
                q1, q2, w1, w2 = st[j, 0], st[j, 1], st[j, 2], st[j, 3]
                f1, f2, h1, h2 = st[j, 4], st[j, 5], st[j, 6], st[j, 7]
                s1, co1, sin2, cos2 = st[j, 13], st[j, 14], st[j, 15], st[j, 16]
                s12 = s1 * cos2 + co1 * sin2        # sin(q1 + q2), cos(q1 + q2) by the
                co12 = co1 * cos2 - s1 * sin2       # addition theorems
                e1 = kin[i, 0] * co1 + kin[i, 1] * co12 - xd[i, 0]
                e2 = kin[i, 0] * s1 + kin[i, 1] * s12 - xd[i, 1]
                if rotated:
                    e1 -= kin[i, 2] * s1 + kin[i, 3] * s12
                    e2 += kin[i, 2] * co1 + kin[i, 3] * co12
                t1, t2 = tanh(e1), tanh(e2)
                sgn1, sgn2 = np.sign(w1), np.sign(w2)
                if v_s > 0.0:
                    sg1, sg2 = tanh(w1 / v_s), tanh(w2 / v_s)
                else:
                    sg1, sg2 = sgn1, sgn2
                a_t = co1 * t2 - s1 * t1
                b_t = co12 * t2 - s12 * t1
                k1, k2 = kp[0] * t1, kp[1] * t2
                a_k = co1 * k2 - s1 * k1
                b_k = co12 * k2 - s12 * k1
                # Eq. (15) at the current estimates, then eq. (14) with the clip of (16).
                j1 = a_t * h1 + b_t * h2
                j2 = b_t * h2
                hb1, hb2 = st[j, 11], st[j, 12]
                c_k = d_k = 0.0
                if rotated:
                    c_t = -co1 * t1 - s1 * t2
                    d_t = -co12 * t1 - s12 * t2
                    c_k = -co1 * k1 - s1 * k2
                    d_k = -co12 * k1 - s12 * k2
                    j1 += c_t * hb1 + d_t * hb2
                    j2 += d_t * hb2
                o1 = -g0[0] * (sg1 * (w1 + eps * j1))
                o2 = -g0[1] * (sg2 * (w2 + eps * j2))
                r1 = g1[0] * (a_k * w1)
                r2 = g1[1] * (b_k * w1 + b_k * w2)
                f1 = clip(f1 + h * o1, lo[0], hi[0])
                f2 = clip(f2 + h * o2, lo[1], hi[1])
                h1 = clip(h1 + h * r1, loj[0], hij[0])
                h2 = clip(h2 + h * r2, loj[1], hij[1])
                # Eq. (11).
                tau1 = sg1 * f1 - (a_k * h1 + b_k * h2) - kv[0] * tanh(w1)
                tau2 = sg2 * f2 - b_k * h2 - kv[1] * tanh(w2)
                if rotated:
                    hb1 = clip(hb1 + h * (g1[2] * (c_k * w1)), loj[2], hij[2])
                    hb2 = clip(hb2 + h * (g1[3] * (d_k * w1 + d_k * w2)), loj[3], hij[3])
                    tau1 -= c_k * hb1 + d_k * hb2
                    tau2 -= d_k * hb2
                    st[j, 11], st[j, 12] = hb1, hb2
                st[j, 8] = peak(st[j, 8], abs(tau1))
                st[j, 9] = peak(st[j, 9], abs(tau2))
                err2 = e1 * e1 + e2 * e2        # |e|^2 >= tol^2: |e| >= 1 mm, no hypot call
                st[j, 10] = err2
                if err2 >= tol2:
                    last[j] = k
                if not np.isfinite(err2):
                    ok[j] = False
                # The plant, eq. (2) (TwoLinkBatch.step).
                c0, c1, c2 = coef[i, 0], coef[i, 1], coef[i, 2]
                m12 = c2 + c1 * cos2
                m11 = c0 + 2 * c1 * cos2
                hh = c1 * sin2
                u1 = tau1 - fs[i, 0] * sgn1
                u2 = tau2 - fs[i, 1] * sgn2
                u1 = u1 + hh * (2 * w1 + w2) * w2
                u2 = u2 - hh * w1 * w1
                det = m11 * c2 - m12 * m12
                w1 = w1 + dt * ((c2 * u1 - m12 * u2) / det)
                w2 = w2 + dt * ((m11 * u2 - m12 * u1) / det)
                d1, d2 = dt * w1, dt * w2
                q1, q2 = q1 + d1, q2 + d2
                if k % RESYNC == RESYNC - 1 or not (abs(d1) < 0.1 and abs(d2) < 0.1):
                    s1, co1, sin2, cos2 = np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2)
                else:       # turned by the step's small angles: no libm call
                    s1, co1 = turn(s1, co1, d1)
                    sin2, cos2 = turn(sin2, cos2, d2)
                st[j, 13], st[j, 14], st[j, 15], st[j, 16] = s1, co1, sin2, cos2
                st[j, 0], st[j, 1] = q1, q2
                st[j, 2], st[j, 3] = w1, w2
                st[j, 4], st[j, 5], st[j, 6], st[j, 7] = f1, f2, h1, h2
        for j in range(count):
            i = first + j
            final[i] = np.sqrt(st[j, 10])
            last_above[i] = last[j]
            peak_abs[i, 0], peak_abs[i, 1] = st[j, 8], st[j, 9]
            fin = ok[j]
            for c in range(17):
                fin = fin and np.isfinite(st[j, c])
            finite[i] = fin
            phi_out[i, 0], phi_out[i, 1] = st[j, 4], st[j, 5]
            phij_out[i, 0], phij_out[i, 1] = st[j, 6], st[j, 7]
            phij_out[i, 2], phij_out[i, 3] = st[j, 11], st[j, 12]
    return final, last_above, peak_abs, finite, phi_out, phij_out


def run_chunk(config, draw, dt, steps):
    """
    Run the Draw of TwoLinkBatch plants under ``config`` for ``steps`` samples from rest.

    ``config.model`` is TwoLinkArm or RotatedPlanarArm(2); the plants' true phi_J
    (``kinematics``) and x_d (``setpoints``) default to their link lengths and the
    config's setpoint.  Returns the BatchResult that loop.closed_loop returns for the
    regulator.step path.
    """
    plants, estimates, q0 = draw.plants, draw.estimates, draw.q0
    n, p2 = len(q0), config.model.p2
    f = np.ascontiguousarray

    def four(values, fill=0.0):     # phi_J-sized rows into the kernel's [a1, a2, b1, b2]
        values = np.asarray(values, dtype=float)
        out = np.full(values.shape[:-1] + (4,), fill)
        out[..., :p2] = values
        return out

    xd = np.broadcast_to(config.setpoint, (n, 2)) if plants.setpoints is None \
        else plants.setpoints
    final, last, peak, finite, phi, phij = _kernel(
        four(plants.true_phi_j), f(np.column_stack(plants.inertia_coefficients), dtype=float),
        f(plants.coulomb_friction, dtype=float), f(estimates.phi_hat, dtype=float),
        four(estimates.phi_j_hat), f(q0, dtype=float), f(xd, dtype=float), config.kp,
        config.kv, float(config.epsilon), config.gamma_dynamic, four(config.gamma_kinematic),
        config.phi_box.lower, config.phi_box.upper, four(config.phi_j_box.lower),
        four(config.phi_j_box.upper), float(config.sign_smoothing), float(dt), int(steps),
        TOLERANCE, p2 == 4)
    return BatchResult(final, last, peak, finite, Estimates(phi, phij[:, :p2]))


_WARM = {}


def warm_up():
    """Compile (or load from the cache) the kernel once per process; return the seconds taken."""
    if 'seconds' not in _WARM:
        start = time.perf_counter()
        z2, z1, one = np.zeros((1, 2)), np.zeros(2), np.ones(2)
        z4, one4 = np.zeros(4), np.ones((1, 4))
        _kernel(one4, np.ones((1, 3)), z2, z2, one4, z2, z2, one, one, 1.0, one, z4,
                z1, one, z4, 2 * one4[0], 0.0, 1e-3, 2, TOLERANCE, True)
        _WARM['seconds'] = time.perf_counter() - start
    return _WARM['seconds']


def set_threads(count):
    """Use ``count`` threads (at most numba.config.NUMBA_NUM_THREADS) for the kernel."""
    numba.set_num_threads(max(1, min(int(count), numba.config.NUMBA_NUM_THREADS)))
