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
A RobotModel built from a URDF: any serial chain of revolute joints.

Frames f = 0..N are the links from base_link (f = 0) to tip_link (f = N); the
N chain joints include fixed ones.  Frame f carries one translation t_f: the
origin of joint f + 1 (in link f), or the tool offset for f = N.  With R_f(q)
the rotation of link f in the base frame, the end effector is

    p(q) = sum_f R_f(q) t_f,        x = R_c p(q)          (eq. 3)

Rotations are known, so x is linear in the components t_fj; those named in
``kinematic_parameters`` are phi_J (Property 6).  The gravity torque is linear in the
products m_l t_fj and m_l c_lj (c_l the centre of mass in link l), which are
regrouped numerically into identifiable base parameters phi (eq. 6).

Both regressors are built from the columns R_f(q) e_j, one per component
"f.j": Y_J[i, fj] = (R_c^T xi x z_i) . R_f e_j and Y[i, fj] = g (e_z x z_i) . R_f e_j
for the joints i that move frame f (z_i the axis of joint i in the base frame).
Entries that vanish at every sampled q are structural zeros, kept exactly 0.
Links hanging off the base-tip path (a hand, fingers beyond tip_link) count as
part of the chain link they hang from, their joints at 0 (core/urdf_bodies.py).
"""

from xml.etree import ElementTree

import numpy as np

from .errors import ConfigError, vector
from .models import RobotModel, signum
from .urdf_bodies import chain_body

_AXES = 'xyz'
_TOL = 1e-9     # |column entry| below this over all samples: structurally zero


def _skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _cross(a, b):
    """Return a x b over the last axis; faster than np.cross for small arrays."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _independent_columns(a, tol):
    """Return the indices of a greedy, left-to-right basis of the columns of ``a``."""
    chosen = []
    for k in range(a.shape[1]):
        if np.linalg.matrix_rank(a[:, chosen + [k]], tol=tol) > len(chosen):
            chosen.append(k)
    return chosen


def check_xml(path: str, parameter: str = 'urdf_path') -> None:
    """Raise ConfigError naming ``parameter`` if the file at ``path`` is not well-formed XML."""
    try:
        ElementTree.parse(path)
    except ElementTree.ParseError as err:
        line, column = err.position
        what = str(err).rsplit(': line ', 1)[0]
        raise ConfigError(parameter, f"'{path}' is not well-formed XML: {what} at line {line}, "
                          f'column {column}; fix the file (truncated? an unclosed tag?)') from None
    except OSError as err:
        raise ConfigError(parameter, f"cannot read '{path}': {err.strerror}") from None


def read_urdf(path: str, parameter: str = 'urdf_path'):
    """
    Return yourdfpy's robot of the URDF file at ``path``; ConfigError naming ``parameter``.

    The XML is checked strictly first: yourdfpy's parser recovers from a syntax error
    and returns what it read up to it, whose fault then shows as a missing link or
    joint instead of the file's own.
    """
    # Imported here: yourdfpy pulls in trimesh and scipy, most of a node's start-up
    # time, which the built-in arm does not need (docs/testing.md).
    import yourdfpy
    check_xml(path, parameter)
    try:
        return yourdfpy.URDF.load(path, load_meshes=False, build_scene_graph=False,
                                  load_collision_meshes=False).robot
    except Exception as err:       # yourdfpy raises what its XML parser raises
        raise ConfigError(parameter, f"cannot read '{path}': {err}") from None


def check_task_space(arm: 'UrdfArm', parameter: str = 'tip_link') -> 'UrdfArm':
    """
    Return ``arm``; ConfigError naming ``parameter`` if its chain has fewer joints than x has axes.

    With n < m the task-space error has directions no joint reaches: a setpoint off
    the arm's reachable set is never settled, and new_config finds no setpoint to choose.
    """
    if arm.n < arm.m:
        raise ConfigError(parameter, f"{arm.n} movable joint(s) ({', '.join(arm.joint_names)}) "
                          f"from '{arm.base_link}' to '{arm.link_names[-1]}', fewer than the "
                          f'{arm.m} axes of the task space: choose a tip link further down the '
                          'chain (or a base link further up)')
    return arm


def rpy_matrix(rpy):
    """Return the rotation R = Rz(yaw) Ry(pitch) Rx(roll) of URDF's roll-pitch-yaw [rad]."""
    (sr, sp, sy), (cr, cp, cy) = np.sin(rpy), np.cos(rpy)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


class UrdfArm(RobotModel):
    """
    Serial revolute arm read from a URDF; task space x = R_c p_ee (m = 3).

    phi_J: the ``kinematic_parameters``, translation components ('<joint>.x', 'tool.z', ...),
    then 'known' (true value 1) lumping the known components that move with
    some joint.  phi: the base gravity parameters ('<link>.moment_<axis>', see
    ``describe_phi``), then 'Fs<i>' when ``friction``.  ``samples`` seeded
    random configurations find the structural zeros and the regrouping.  The ten
    constructor arguments are keyword-only, one per controller parameter of the model.

    Attributes besides RobotModel's: joint_names, effort_limits, link_names
    (frames 1..N) with their masses, coms and the URDF's Coulomb levels
    (coulomb); component_names (all t_fj); full_names and base_map
    (phi = base_map @ full products).
    """

    def __init__(self, *, urdf_path, base_link, tip_link, tool_offset=(0.0, 0.0, 0.0),
                 kinematic_parameters=None, camera_rotation=np.eye(3), gravity=9.81,
                 friction=False, samples=128, seed=0):
        robot = read_urdf(urdf_path)
        self.urdf_path, self.base_link = str(urdf_path), base_link
        self.camera_rotation = np.asarray(camera_rotation, dtype=float)
        rc = self.camera_rotation
        if rc.shape != (3, 3) or not np.allclose(rc @ rc.T, np.eye(3), atol=1e-9) \
                or np.linalg.det(rc) < 0:
            raise ConfigError('camera_rotation', f'expected a 3x3 rotation matrix, got {rc!r}')
        if not (np.isfinite(gravity) and gravity >= 0):
            raise ConfigError('gravity', f'expected a magnitude >= 0, got {gravity!r}')
        self.gravity = float(gravity)
        self.friction = bool(friction)
        chain = self._chain(robot, base_link, tip_link)
        self._build_kinematics(chain, vector('tool_offset', tool_offset, 3))
        self.m = 3
        rng = np.random.default_rng(seed)
        rot = self._rotations(rng.uniform(-np.pi, np.pi, (samples, self.n)))
        self._build_jacobian(rot, kinematic_parameters)
        self._build_gravity(robot, rot)

    # -- construction -----------------------------------------------------------------

    @staticmethod
    def _chain(robot, base_link, tip_link):
        """Return the joints from base_link to tip_link, in chain order."""
        links = {link.name: link for link in robot.links}
        for name, value in (('base_link', base_link), ('tip_link', tip_link)):
            if value not in links:
                raise ConfigError(name, f"no link '{value}' in the URDF")
        parent_joint = {joint.child: joint for joint in robot.joints}
        chain, link = [], tip_link
        while link != base_link:
            if link not in parent_joint or len(chain) > len(parent_joint):
                raise ConfigError('base_link', f"'{base_link}' is not an ancestor of tip_link "
                                  f"'{tip_link}'")
            chain.append(parent_joint[link])
            link = parent_joint[link].parent
        for joint in chain:
            if joint.type not in ('revolute', 'continuous', 'fixed'):
                raise ConfigError('urdf_path', f"joint '{joint.name}' is {joint.type}; only "
                                  'revolute, continuous and fixed joints are supported')
            if joint.mimic is not None:
                raise ConfigError('urdf_path', f"joint '{joint.name}' mimics another joint")
        return chain[::-1]

    def _build_kinematics(self, chain, tool_offset):
        """Store per-joint rotations and the translations t_f of the frames."""
        # Joint f + 1 turns frame f into f + 1 by origin_rot @ Rot(axis, q) with
        # Rot = I + sin q K + (1 - cos q) K^2: keep origin_rot, origin_rot K, origin_rot K^2.
        self._steps, axes, child_frame, names, limits, coulomb = [], [], [], [], [], []
        translations = []
        for f, joint in enumerate(chain):
            origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, float)
            translations.append(origin[:3, 3])
            if joint.type == 'fixed':
                self._steps.append((origin[:3, :3], None, None, None))
                continue
            axis = np.asarray(joint.axis, dtype=float)
            if not np.linalg.norm(axis) > 0:
                raise ConfigError('urdf_path', f"joint '{joint.name}' has a zero axis")
            axis = axis / np.linalg.norm(axis)
            k = _skew(axis)
            self._steps.append((origin[:3, :3], origin[:3, :3] @ k, origin[:3, :3] @ k @ k,
                                len(names)))
            axes.append(axis)
            child_frame.append(f + 1)
            names.append(joint.name)
            limit = joint.limit.effort if joint.limit is not None else None
            limits.append(np.inf if limit is None else float(limit))
            friction = joint.dynamics.friction if joint.dynamics is not None else None
            coulomb.append(0.0 if friction is None else float(friction))
        if not names:
            raise ConfigError('tip_link', 'no revolute joint between base_link and tip_link')
        translations.append(tool_offset)
        self.n = len(names)
        self.joint_names = tuple(names)
        self.link_names = tuple(joint.child for joint in chain)
        self.effort_limits = np.array(limits)
        self.coulomb = np.array(coulomb)
        self._axes = np.array(axes)
        self._child_frame = np.array(child_frame)
        self._values = np.concatenate(translations)              # t_fj, index 3 f + j
        self.component_names = tuple(f'{joint}.{a}' for joint in [j.name for j in chain]
                                     + ['tool'] for a in _AXES)
        frames = np.repeat(np.arange(len(chain) + 1), 3)
        # moves[i, fj]: joint i turns frame f (its child frame is f or an earlier one).
        self._moves = self._child_frame[:, None] <= frames[None, :]

    def _build_jacobian(self, rot, uncertain):
        """Choose phi_J; the zero-column components become the constant of eq. (3)."""
        cols = self._frame_columns(rot)                            # (S, 3, 3 F)
        z = self._joint_axes(rot)                                  # (S, n, 3)
        norms = np.linalg.norm(_cross(z[:, :, None, :], np.swapaxes(cols, -1, -2)[:, None]),
                               axis=-1)
        self._j_pattern = self._moves & (norms.max(axis=0) > _TOL)      # (n, 3 F)
        moving = self._j_pattern.any(axis=0)
        names = self.component_names
        if uncertain is None:
            uncertain = [c for k, c in enumerate(names) if moving[k]
                         and abs(self._values[k]) > 1e-12]
        index = {c: k for k, c in enumerate(names)}
        for c in uncertain:
            if c not in index:
                raise ConfigError('kinematic_parameters', f"unknown kinematic parameter '{c}' "
                                  f"(expected '<joint>.x|y|z' or 'tool.x|y|z': "
                                  f"{', '.join(names)})")
            if not moving[index[c]]:
                raise ConfigError('kinematic_parameters', f"'{c}' does not affect the Jacobian "
                                  '(it lies before the first joint or along the axes of the '
                                  'joints before it), so it cannot be estimated')
        if len(set(uncertain)) != len(uncertain):
            raise ConfigError('kinematic_parameters', f'repeated names in {list(uncertain)}')
        chosen = [index[c] for c in uncertain]
        known = moving & (np.abs(self._values) > 1e-12)
        known[chosen] = False
        # weights[fj, k]: how much of column fj phi_J[k] carries (t_fj for 'known').
        weights = np.zeros((len(names), len(chosen) + int(known.any())))
        weights[chosen, np.arange(len(chosen))] = 1.0
        if known.any():
            weights[known, -1] = self._values[known]
        self.phi_j_names = tuple(uncertain) + (('known',) if known.any() else ())
        self._uncertain = np.array(chosen, dtype=int)
        self._j_used = np.flatnonzero(weights.any(axis=1))
        self._j_weights = weights[self._j_used]
        self._j_mask = self._j_pattern[:, self._j_used]
        # A zero column means d(R_f e_j)/dq = 0: that translation is a constant vector.
        fixed = ~moving * self._values
        self._constant = self._frame_columns(self._rotations(np.zeros(self.n))) @ fixed
        self._known = known

    def _build_gravity(self, robot, rot):
        """Regroup the products m_l t_fj, m_l c_lj into base parameters (Gautier-Khalil)."""
        self.masses, coms = np.zeros(len(self.link_names)), np.zeros((len(self.link_names), 3))
        chain_links = set(self.link_names) | {self.base_link}
        for a, name in enumerate(self.link_names):
            self.masses[a], coms[a], _ = chain_body(robot, name, chain_links)
        self.coms = coms
        # Full products, ordered by the column fj they multiply: m_a t_fj for link
        # frames a > f, and m_f c_fj; only frames f that some joint moves.
        self._full = []                                      # (column fj, link a, is_com)
        frames = len(self.link_names) + 1
        for fj in np.flatnonzero(self._moves.any(axis=0)):
            f = fj // 3
            self._full.append((fj, f, True))
            self._full.extend((fj, a, False) for a in range(f + 1, frames))
        self.full_names = tuple(
            f'm[{self.link_names[a - 1]}]*'
            + (f'c[{self.link_names[a - 1]}].{_AXES[fj % 3]}' if com
               else self.component_names[fj]) for fj, a, com in self._full)
        self._full_columns = np.array([fj for fj, _, _ in self._full], dtype=int)
        sampled = self._gravity_columns(rot)[..., self._full_columns]      # (S, n, full)
        pattern = np.abs(sampled).max(axis=0) > _TOL * self.gravity
        stacked = (sampled * pattern).reshape(-1, len(self._full))
        base = _independent_columns(stacked, _TOL * self.gravity * len(stacked)) \
            if self.gravity else []
        others = [k for k in range(len(self._full)) if k not in base]
        # phi_b = phi_1 + K phi_2 with stacked[:, others] = stacked[:, base] K.
        self.base_map = np.zeros((len(base), len(self._full)))
        self.base_map[:, base] = np.eye(len(base))
        if base:
            coef = np.linalg.lstsq(stacked[:, base], stacked[:, others], rcond=None)[0]
            self.base_map[:, others] = np.where(np.abs(coef) < 1e-10, 0.0, coef)
        self._g_used = self._full_columns[base]
        self._g_mask = pattern[:, base]
        link_of = [self.link_names[fj // 3 - 1] for fj in self._g_used]
        self.phi_names = tuple(f'{link}.moment_{_AXES[fj % 3]}'
                               for link, fj in zip(link_of, self._g_used)) \
            + (tuple(f'Fs{i + 1}' for i in range(self.n)) if self.friction else ())

    # -- geometry ---------------------------------------------------------------------

    def _rotations(self, q):
        """Return R_f(q) for f = 0..N, shape (..., N + 1, 3, 3)."""
        q = np.asarray(q, dtype=float)
        sin, cos = np.sin(q)[..., None, None], np.cos(q)[..., None, None]
        rot = np.broadcast_to(np.eye(3), q.shape[:-1] + (3, 3))
        out = [rot]
        for origin, k1, k2, i in self._steps:
            local = origin if i is None else origin + sin[..., i, :, :] * k1 \
                + (1.0 - cos[..., i, :, :]) * k2
            rot = rot @ local
            out.append(rot)
        return np.stack(out, axis=-3)

    @staticmethod
    def _frame_columns(rot):
        """Return the vectors R_f e_j as the columns of one (..., 3, 3 (N + 1)) array."""
        return np.swapaxes(rot, -3, -2).reshape(rot.shape[:-3] + (3, -1))

    def _joint_axes(self, rot):
        """Return z_i = R_{child(i)} a_i in the base frame, shape (..., n, 3)."""
        return (rot[..., self._child_frame, :, :] @ self._axes[:, :, None])[..., 0]

    def _gravity_columns(self, rot):
        """Return [joint i moves frame f] g (e_z x z_i) . R_f e_j, shape (..., n, 3 (N + 1))."""
        z = self._joint_axes(rot)
        w = self.gravity * np.stack([-z[..., 1], z[..., 0], np.zeros_like(z[..., 0])], -1)
        return (w @ self._frame_columns(rot)) * self._moves

    # -- RobotModel -------------------------------------------------------------------

    def forward_kinematics(self, q, phi_j):
        """Return x = R_c (p_const + sum_k phi_J,k sum_fj w_fj,k R_f(q) e_j), eq. (3)."""
        cols = self._frame_columns(self._rotations(q))[..., self._j_used]
        lengths = self._j_weights @ np.asarray(phi_j, dtype=float)[..., None]
        return (self._constant + (cols @ lengths)[..., 0]) @ self.camera_rotation.T

    def chain_points(self, q, phi_j):
        """
        Return the origins of frames 0..N and the end effector (N + 2, 3), in the task frame.

        Frame f + 1 sits at p_f + R_f t_f, with the translations t_f of ``phi_j``
        (the uncertain components estimated, the others the URDF's).
        """
        translations = self._translations(phi_j).reshape(-1, 3)          # t_0 .. t_N (tool)
        rot = self._rotations(np.asarray(q, dtype=float))                 # R_0 .. R_N
        steps = (rot @ translations[:, :, None])[:, :, 0]
        points = np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
        return points @ self.camera_rotation.T

    def Y_J(self, q, xi):  # noqa: N802
        """Return Y_J[i, k] = sum_fj w_fj,k (R_c^T xi x z_i) . R_f e_j (Property 6)."""
        rot = self._rotations(q)
        xi_base = np.asarray(xi, dtype=float) @ self.camera_rotation      # R_c^T xi
        u = _cross(xi_base[..., None, :], self._joint_axes(rot))
        cols = u @ self._frame_columns(rot)[..., self._j_used]
        return (cols * self._j_mask) @ self._j_weights

    def Y(self, q, qdot, v_s=0.0):  # noqa: N802
        """Return [g (e_z x z_i) . R_f e_j for the base columns fj, diag sgn(qdot)], eq. (6)."""
        grav = self._gravity_columns(self._rotations(q))[..., self._g_used] * self._g_mask
        if not self.friction:
            return grav
        friction = signum(np.asarray(qdot, dtype=float), v_s)[..., None] * np.eye(self.n)
        batch = np.broadcast_shapes(grav.shape[:-2], friction.shape[:-2])
        return np.concatenate([np.broadcast_to(grav, batch + grav.shape[-2:]),
                               np.broadcast_to(friction, batch + friction.shape[-2:])], -1)

    def Y_bound(self):  # noqa: N802
        """Return g where Y_ij is not structurally zero (|Y_ij| <= ||g x z_i||), 1 on sgn."""
        bound = self.gravity * self._g_mask
        return np.hstack([bound, np.eye(self.n)]) if self.friction else bound

    def gravity_bound(self, phi_abs):
        """
        Return g sum_f ||(phi_abs_fj)_j||_2 per joint, the fj the row's gravity columns (n,).

        Row i of G is sum_f g (e_z x z_i) . R_f v_f with v_f = sum_j phi_fj e_j, and
        |w . R_f v| <= ||w|| ||v|| with ||e_z x z_i|| <= 1: one Euclidean norm per frame,
        not the sum of |phi_fj| that Y_bound gives (docs/design.md, "The bound's parts").
        """
        phi_abs = np.asarray(phi_abs, dtype=float)[:self._g_used.size]
        frames = self._g_used // 3
        out = np.zeros(self.n)
        for f in np.unique(frames):
            in_frame = self._g_mask & (frames == f)                     # (n, base)
            out += np.sqrt((in_frame * phi_abs ** 2).sum(axis=1))
        return self.gravity * out

    def Y_J_bound(self):  # noqa: N802
        """
        Return 1 where ||z_i x R_f e_j|| (<= 1) is not structurally zero; see 'known' below.

        The 'known' entry of row i is ||sum_f z_i x R_f t_f,known|| over the
        frames that joint i moves, at most sum_f of the norm of the known
        components of t_f whose entries are not structurally zero.
        """
        bound = (self._j_mask @ (self._j_weights != 0)).astype(float)   # 1 per column
        if 'known' in self.phi_j_names:
            parts = (self._j_pattern * self._known * self._values) ** 2
            bound[:, -1] = np.sqrt(parts.reshape(self.n, -1, 3).sum(-1)).sum(-1)
        return bound

    def max_reach(self, phi_j_abs):
        """Return ||p_const|| + sum_f ||bound on the moving part of t_f|| (triangle inequality)."""
        abs_max = np.abs(vector('phi_j_abs', phi_j_abs, self.p2))
        moving = np.zeros(self._values.size)
        moving[self._j_used] = np.abs(self._j_weights) @ abs_max
        reach = np.sqrt((moving.reshape(-1, 3) ** 2).sum(-1)).sum()
        return float(np.linalg.norm(self._constant) + reach)

    def layout(self):
        """
        Return the arrays behind R_f(q), Y_J and Y as a dict, for compiled copies of them.

        Per chain joint c (frame c to c + 1): origin_rot, origin_k1, origin_k2 (N, 3, 3)
        and joint (N,), the index i of a revolute joint or -1 for a fixed one (then
        R = origin_rot); per joint i: axes (n, 3) and child_frame (n,); translations
        (N + 1, 3), the URDF's t_f (the last the tool); uncertain, the flat indices
        3 f + j of phi_J's components; j_used, j_weights, j_mask and g_used, g_mask,
        the columns fj = 3 f + j of Y_J and of Y's gravity part and their patterns.
        """
        steps = self._steps
        return {'origin_rot': np.array([s[0] for s in steps]),
                'origin_k1': np.array([s[0] * 0.0 if s[3] is None else s[1] for s in steps]),
                'origin_k2': np.array([s[0] * 0.0 if s[3] is None else s[2] for s in steps]),
                'joint': np.array([-1 if s[3] is None else s[3] for s in steps]),
                'axes': self._axes.copy(), 'child_frame': self._child_frame.copy(),
                'translations': self._values.reshape(-1, 3).copy(),
                'uncertain': self._uncertain.copy(), 'j_used': self._j_used.copy(),
                'j_weights': self._j_weights.copy(), 'j_mask': self._j_mask.copy(),
                'g_used': self._g_used.copy(), 'g_mask': self._g_mask.copy()}

    # -- parameter values -------------------------------------------------------------

    def phi_j_values(self, scale=1.0):
        """Return the URDF's phi_J, its uncertain components times ``scale``; 'known' = 1."""
        known = [1.0] if 'known' in self.phi_j_names else []
        return np.concatenate([self._values[self._uncertain] * scale, known])

    def _translations(self, phi_j):
        """Return all t_fj: the uncertain ones from phi_J (its 'known' entry ignored)."""
        values = self._values.copy()
        if phi_j is not None:
            values[self._uncertain] = vector('phi_j', phi_j, self.p2)[:self._uncertain.size]
        return values

    def full_gravity_regressor(self, q):
        """Return Y_full(q) (..., n, len(full_names)): gravity in the product parameters."""
        return self._gravity_columns(self._rotations(q))[..., self._full_columns]

    def full_values(self, masses=None, coms=None, phi_j=None):
        """Return the products m_l t_fj and m_l c_lj named in ``full_names``."""
        masses = self.masses if masses is None else vector('masses', masses, self.masses.size)
        coms = self.coms if coms is None else np.asarray(coms, dtype=float)
        if coms.shape != self.coms.shape:
            raise ConfigError('coms', f'expected shape {self.coms.shape}, got {coms.shape}')
        values = self._translations(phi_j)
        return np.array([masses[a - 1] * (coms[a - 1, fj % 3] if com else values[fj])
                         for fj, a, com in self._full])

    def phi_values(self, masses=None, coms=None, phi_j=None, coulomb=None):
        """Return phi: base_map @ full_values (then Coulomb levels, default the URDF's)."""
        base = self.base_map @ self.full_values(masses, coms, phi_j)
        if not self.friction:
            return base
        coulomb = self.coulomb if coulomb is None else vector('coulomb', coulomb, self.n)
        return np.concatenate([base, coulomb])

    def phi_bounds(self, mass_lower, mass_upper, phi_j_lower, phi_j_upper, com_lower=None,
                   com_upper=None, coulomb_lower=None, coulomb_upper=None):
        """
        Return (lower, upper) boxes on phi (eq. 7) by interval arithmetic.

        Each product m t lies between the extreme corner products of its two
        intervals; phi_b = base_map @ products then takes, per term, the end of
        the interval that the coefficient's sign selects.  Known translations,
        and the centres of mass and Coulomb levels left out, are the URDF's.
        Conservative: correlations between products are ignored.
        """
        m_lo = vector('mass_lower', mass_lower, self.masses.size)
        m_hi = vector('mass_upper', mass_upper, self.masses.size)
        t_lo, t_hi = self._translations(phi_j_lower), self._translations(phi_j_upper)
        c_lo, c_hi = (self.coms if c is None else np.asarray(c, dtype=float)
                      for c in (com_lower, com_upper))
        if c_lo.shape != self.coms.shape or c_hi.shape != self.coms.shape:
            raise ConfigError('com_lower', f'com_lower and com_upper need shape {self.coms.shape}')
        for name, lo, hi in (('mass_upper', m_lo, m_hi), ('phi_j_upper', t_lo, t_hi),
                             ('com_upper', c_lo, c_hi)):
            if np.any(lo > hi):
                raise ConfigError(name, 'lies below its lower bound')
        lower, upper = [], []
        for fj, a, com in self._full:
            other = (c_lo[a - 1, fj % 3], c_hi[a - 1, fj % 3]) if com else (t_lo[fj], t_hi[fj])
            corners = [m * v for m in (m_lo[a - 1], m_hi[a - 1]) for v in other]
            lower.append(min(corners))
            upper.append(max(corners))
        pos, neg = np.maximum(self.base_map, 0.0), np.minimum(self.base_map, 0.0)
        lower, upper = np.array(lower), np.array(upper)
        box = (pos @ lower + neg @ upper, pos @ upper + neg @ lower)
        if not self.friction:
            return box
        fs_lo = self.coulomb if coulomb_lower is None else vector('coulomb_lower',
                                                                  coulomb_lower, self.n)
        fs_hi = self.coulomb if coulomb_upper is None else vector('coulomb_upper',
                                                                  coulomb_upper, self.n)
        return np.concatenate([box[0], fs_lo]), np.concatenate([box[1], fs_hi])

    def describe_phi(self):
        """Return one line per base parameter: its name = its combination of products."""
        lines = []
        for name, row in zip(self.phi_names, self.base_map):
            terms = [f'{c:+.6g}*{full}' for c, full in zip(row, self.full_names) if c]
            lines.append(f'{name} = ' + ' '.join(terms))
        return lines
