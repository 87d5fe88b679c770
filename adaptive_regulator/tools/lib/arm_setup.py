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
A first parameter file for a URDF arm: what ``new_config`` writes (docs/new_arm.md).

The chain is checked first (``chain_masses``), then ``ArmSetup`` chooses the
start pose and the setpoint (the true arm's forward kinematics, away from
singular poses), the boxes around the URDF's values, and gains that the
a-priori bound accepts; ``passive_run`` tells whether PyBullet integrates the
arm at the time step; ``config_text`` renders the commented YAML.
"""

from collections import defaultdict
import os
import time
from typing import NamedTuple

import numpy as np

from ...core.bounds import bound_breakdown
from ...core.errors import ConfigError
from ...core.plant import JointFriction
from ...core.urdf_model import check_task_space, read_urdf, UrdfArm

PHI_J_BOX = (0.75, 1.25)        # the phi_J box, times the URDF's lengths
PHI_J_START = 1.2               # estimates start 20 % long
MASS_WIDTHS = (0.3, 0.2, 0.1, 0.05)     # the link-mass box 1 +- w, the widest that fits
MASS_START = 0.8                # times the URDF's masses, or the box's lower end
DYNAMIC_SHARE = 0.7             # of each limit that gravity and friction may take
KP_SHARE = 0.5                  # of the largest Kp the bound allows
KV_STEP_SHARE = 0.4             # kv_i dt / M_ii at most this (docs/urdf_arms.md: << 2)
KV_FLOOR = 0.025                # of that cap: damps a joint the task spring does not hold
CANDIDATES = 256                # seeded poses tried for q0 and for the setpoint
SETPOINT_DISTANCE = (0.1, 0.3)  # |x_d - x(q0)| as a share of the arm's reach
PASSIVE_SECONDS = 0.5
START_GAINS = {'epsilon': 10.0, 'gamma_kinematic': 0.01, 'gamma_gravity': 50.0,
               'gamma_friction': 10.0}


class Chain(NamedTuple):
    """Mass that hangs off the chain below the tip: the model counts it as the tip's."""

    beyond_tip: float           # kg below tip_link (a gripper, its joints at 0)
    root: str                   # the URDF's root link, the default base_link


def _subtree(children, links, joint):
    """Return (mass, movable joint names) of the subtree below ``joint``."""
    mass, movable, stack = 0.0, [], [joint]
    while stack:
        j = stack.pop()
        if j.type != 'fixed':
            movable.append(j.name)
        inertial = links[j.child].inertial
        mass += inertial.mass if inertial is not None else 0.0
        stack.extend(children[j.child])
    return mass, movable


def chain_masses(robot, base_link, tip_link):
    """
    Return the Chain of base_link..tip_link; ConfigError for a branch the model cannot hold.

    A link between the base and the tip that carries a side branch with a movable
    joint is refused (a pan-tilt camera, say: the model would hold it rigid); a
    fixed branch rides with its link, and what hangs below the tip is reported.
    """
    links = {link.name: link for link in robot.links}
    children = defaultdict(list)
    for joint in robot.joints:
        children[joint.parent].append(joint)
    root = next(name for name in links if name not in {j.child for j in robot.joints})
    for name, value in (('--base', base_link or root), ('--tip', tip_link)):
        if value not in links:
            raise ConfigError(name, f"no link '{value}' in the URDF (links: {', '.join(links)})")
    parent = {joint.child: joint for joint in robot.joints}
    path, link = [tip_link], tip_link
    while link != (base_link or root):
        if link not in parent:
            raise ConfigError('--base', f"'{base_link}' is not an ancestor of '{tip_link}'")
        link = parent[link].parent
        path.append(link)
    on_path = set(path)
    for link in path[1:-1]:
        for joint in children[link]:
            if joint.child in on_path:
                continue
            mass, movable = _subtree(children, links, joint)
            if movable:
                raise ConfigError('--tip', f"link '{link}' between the base and the tip "
                                  f"carries a branch ('{joint.child}': {mass:g} kg, movable "
                                  f"joints {', '.join(movable)}) that the model would hold "
                                  'rigid; fix those joints in the URDF, or choose a tip on '
                                  'a chain without movable side branches')
    beyond = sum(_subtree(children, links, j)[0] for j in children[tip_link])
    return Chain(beyond, root)


def _ranges(robot, names, reach=1.5):
    """Return the joints' (lower, upper): their URDF limits' inner 80 %, within +-reach rad."""
    joints = {j.name: j for j in robot.joints}
    lower, upper = [], []
    for name in names:
        limit = joints[name].limit
        lo, hi = (-np.pi, np.pi) if limit is None or limit.lower is None or \
            limit.upper is None or limit.lower >= limit.upper else (limit.lower, limit.upper)
        middle, half = (lo + hi) / 2, 0.4 * (hi - lo)
        lower.append(max(middle - half, -reach))
        upper.append(min(middle + half, reach))
    return np.array(lower), np.array(upper)


def draw_poses(robot, model, rng, count=CANDIDATES):
    """Return ``count`` seeded poses (count, n) inside the joints' working ranges."""
    lower, upper = _ranges(robot, model.joint_names)
    return rng.uniform(lower, upper, (count, model.n))


def smallest_inertias(arm, poses):
    """Return the smallest M_ii of each joint over ``poses``: the kv_i dt / M_ii rule's M_ii."""
    return np.min([np.diag(arm.mass_matrix(q)) for q in poses], axis=0)


def read_robot(path):
    """Return yourdfpy's robot of the URDF at ``path``; ConfigError('urdf') if it cannot."""
    if not os.path.isfile(path):
        raise ConfigError('urdf', f"no file '{path}'")
    return read_urdf(path, 'urdf')


def plant_arm(model, q0, dt, base_parameter='base_link'):
    """
    Return the PyBulletArm of ``model``'s URDF at q0, at rest: the plant the sim node builds.

    The plant fixes the URDF's root, so joints that move between the root and the
    model's base_link are refused (ConfigError naming ``base_parameter``).  Its
    friction is the URDF's <dynamics friction>, as the sim section new_config writes.
    """
    from sim_bridge.pybullet_arm import PyBulletArm
    arm = PyBulletArm(model.urdf_path, model.link_names[-1], [0.0, 0.0, 0.0],
                      [0.0, 0.0, -model.gravity],
                      JointFriction(model.coulomb.copy(), np.zeros(model.n)), q0,
                      np.zeros(model.n), dt)
    if arm.joint_names != list(model.joint_names):
        arm.close()
        raise ConfigError(base_parameter, "joints between the URDF's root and "
                          f"'{model.base_link}' move ({arm.joint_names} against "
                          f'{list(model.joint_names)}); the plant fixes the root: give the '
                          "root's name")
    return arm


def damping_ratios(model, kv, dt, seed=0):
    """
    Return (M_ii, kv_i dt / M_ii) of a URDF model, M_ii the smallest over seeded poses.

    The sampled damping chatters as kv_i dt / M_ii nears 2 (docs/urdf_arms.md).
    """
    robot = read_robot(model.urdf_path)
    arm = plant_arm(model, np.zeros(model.n), dt)
    try:
        inertias = smallest_inertias(arm, draw_poses(robot, model, np.random.default_rng(seed)))
    finally:
        arm.close()
    return inertias, np.asarray(kv) * dt / inertias


def _sigma_min(model, q, phi_j):
    """Return the smallest singular value of J(q) for each row of q."""
    return np.linalg.svd(model.jacobian(q, phi_j), compute_uv=False)[..., -1]


class ArmSetup:
    """
    The choices of a first parameter file for one URDF arm (no file written).

    ``model`` is the controller's UrdfArm with the chosen friction; ``arm`` (a
    sim_bridge PyBulletArm) gives M(q).  Attributes: q0, setpoint, kp, kv,
    M_ii (the smallest diagonal of M over the candidates), breakdown.
    """

    def __init__(self, model, robot, arm, dt, seed=0):
        self.model, self.dt = model, dt
        rng = np.random.default_rng(seed)
        lower, upper = _ranges(robot, model.joint_names)
        self.phi_j = model.phi_j_values()
        candidates = draw_poses(robot, model, rng)
        self.q0 = candidates[np.argmax(_sigma_min(model, candidates, self.phi_j))]
        reach = model.max_reach(np.abs(self.phi_j))
        x0 = model.forward_kinematics(self.q0, self.phi_j)
        goals = np.clip(self.q0 + rng.uniform(-0.6, 0.6, (CANDIDATES, model.n)), lower, upper)
        distance = np.linalg.norm(model.forward_kinematics(goals, self.phi_j) - x0, axis=-1)
        fits = (distance >= SETPOINT_DISTANCE[0] * reach) & \
            (distance <= SETPOINT_DISTANCE[1] * reach)
        if not fits.any():
            raise ConfigError('--tip', f'no pose within 0.6 rad of q0 moves the end effector '
                              f'{SETPOINT_DISTANCE[0]:g}-{SETPOINT_DISTANCE[1]:g} of its reach '
                              f'({reach:.3g} m): is the tip on the moving chain?')
        goals = goals[fits]
        self.q_d = goals[np.argmax(_sigma_min(model, goals, self.phi_j))]
        self.setpoint = model.forward_kinematics(self.q_d, self.phi_j)
        self.M_ii = smallest_inertias(arm, candidates)
        self._M_d = np.diag(arm.mass_matrix(self.q_d))
        # Placeholders of the first rendering, which ``gains`` reads back.
        self.kp, self.kv, self.breakdown = np.ones(3), np.full(model.n, 1e-3), None
        self.mass_box = (1.0 - MASS_WIDTHS[0], 1.0 + MASS_WIDTHS[0])

    def dynamic_share(self, config):
        """Return the largest share of a limit that the dynamic part of the bound takes."""
        return float(np.max(self._dynamic_shares(config)))

    def _dynamic_shares(self, config):
        free = bound_breakdown(config, kp=np.ones(3), kv=np.zeros(self.model.n))
        return free.dynamic / free.limits

    def mass_box_breach(self, config) -> str:
        """
        Return what breaks the mass-box rule of docs/new_arm.md in ``config``, or ''.

        The rule: gravity and friction take at most DYNAMIC_SHARE of every limit, so
        that the task spring keeps a useful kp.  Read at the narrowest box, the last.
        """
        shares = self._dynamic_shares(config)
        worst = int(np.argmax(shares))
        if shares[worst] <= DYNAMIC_SHARE:
            return ''
        return (f'at the narrowest link-mass box, 1 +- {MASS_WIDTHS[-1]:g}, gravity and '
                f'friction take {100 * shares[worst]:.0f} % of the effort limit of joint '
                f"'{self.model.joint_names[worst]}' ({self.model.effort_limits[worst]:g} N m), "
                f'more than the {100 * DYNAMIC_SHARE:.0f} % that leaves the task spring a '
                "useful kp: raise that joint's <limit effort> if the drive allows it, reduce "
                'the payload (the masses at and below the tip), or narrow '
                'mass_scale_lower/upper by hand')

    def gains(self, config):
        """
        Set kp and kv for ``config`` (built with kp = 1 per axis and kv = 0).

        kp: KP_SHARE of the largest Kp the bound allows.  kv_i: the critical damping
        2 sqrt(k_i M_ii) of joint i's stiffness k_i = kp ||J_i(q_d)||^2 under the
        task-space spring, at most KV_STEP_SHARE M_ii / dt (the sampled damping
        chatters near 2) and at least KV_FLOOR of that (a joint along the tool axis has
        no stiffness), and at most half of what the bound leaves the joint.
        """
        free = bound_breakdown(config, kp=np.ones(3), kv=np.zeros(self.model.n))
        scale = free.kp_scale_max()
        if scale <= 0:
            raise ConfigError('effort_limits', 'the gravity and friction bound alone reaches '
                              'a limit: ' + '; '.join(free.fixes()))
        kp = float(f'{KP_SHARE * scale:.3g}')
        stiffness = kp * (self.model.jacobian(self.q_d, self.phi_j) ** 2).sum(axis=0)
        room = free.limits - free.dynamic - kp * free.kinematic_per_kp * np.sqrt(3)
        cap = KV_STEP_SHARE * self.M_ii / self.dt
        kv = np.minimum(np.clip(2 * np.sqrt(stiffness * self._M_d), KV_FLOOR * cap, cap),
                        0.5 * room)
        self.kp = np.full(3, kp)
        self.kv = np.array([float(f'{v:.3g}') for v in kv])
        self.breakdown = bound_breakdown(config, kp=self.kp, kv=self.kv)
        return self.kp, self.kv


def passive_run(arm, dt, seconds=PASSIVE_SECONDS):
    """
    Step ``arm`` (time step ``dt``) with zero effort for ``seconds``; return (t, why) or None.

    Under gravity alone a sound URDF falls at a few rad/s; one PyBullet cannot
    integrate at the time step spins up within milliseconds (docs/nodes.md#physics-failure).
    """
    for k in range(round(seconds / dt)):
        arm.step(np.zeros(arm.n))
        why = arm.physics_failure()
        if why:
            return (k + 1) * dt, why
    return None


def load_model(urdf_path, base_link, tip_link, tool, gravity, friction):
    """Return the controller's UrdfArm (all uncertain lengths) for these choices."""
    return check_task_space(UrdfArm(urdf_path=urdf_path, base_link=base_link,
                                    tip_link=tip_link, tool_offset=tool, gravity=gravity,
                                    friction=friction), '--tip')


def _list(values):
    """Return a YAML flow list of floats, each with a decimal point (rcl's double[])."""
    return '[' + ', '.join(repr(float(f'{v:.6g}')) for v in values) + ']'


def _names(values):
    return '[' + ', '.join(values) + ']'


def config_text(s, urdf_arg, base_link, tip_link, tool, gravity, fs_upper, chain, source):
    """Return the commented YAML for both nodes of ArmSetup ``s`` (after ``gains``)."""
    m = s.model
    lo = np.minimum(s.phi_j * PHI_J_BOX[0], s.phi_j * PHI_J_BOX[1])
    hi = np.maximum(s.phi_j * PHI_J_BOX[0], s.phi_j * PHI_J_BOX[1])
    start = s.phi_j * PHI_J_START
    if m.phi_j_names[-1] == 'known':        # the known components, lumped: box [1, 1]
        lo[-1] = hi[-1] = start[-1] = 1.0
    n_gravity = len(m.phi_names) - (m.n if m.friction else 0)
    gamma = [START_GAINS['gamma_gravity']] * n_gravity + \
        [START_GAINS['gamma_friction']] * (m.n if m.friction else 0)
    bound = '' if s.breakdown is None else \
        f'  The a-priori bound is {_list(s.breakdown.total)} N m.'
    beyond = (f'\n# {chain.beyond_tip:g} kg hang below {tip_link} (a gripper?): the model '
              f'counts them as part of\n# {tip_link}, their joints held at 0 '
              '(docs/urdf_arms.md#gravity).' if chain.beyond_tip > 0 else '')
    friction = (f'    # Static friction Fs [N m], one value for all joints: the box '
                f'[0, {fs_upper:g}] is adapted\n    # from 0 (eq. 6; docs/urdf_arms.md).  '
                '[0.0] everywhere turns it off.\n' if m.friction else
                '    # Static friction Fs [N m], one value for all joints: [0.0] is off.  Give '
                'new_config\n    # --friction FS for a box [0, FS] (docs/urdf_arms.md).\n')
    return f"""# Written by {source}.
# A first parameter file for both nodes; check it with
#   bound FILE        (the a-priori torque bound against effort_limits)
#   tune FILE         (gains that settle the plants the boxes allow)
#   demo --config FILE --duration 10
# Units are SI (docs/parameters.md); the walkthrough is docs/new_arm.md.{beyond}
regulator:
  ros__parameters:
    joints: {_names(m.joint_names)}
    model: urdf
    urdf_path: {urdf_arg}
    base_link: {base_link}
    tip_link: {tip_link}
    tool_offset: {_list(tool)}    # [m] the end-effector point in the {tip_link} frame
    gravity: {float(gravity)!r}    # [m/s^2] {n_gravity} base gravity parameters
    # phi_J, in this order: {', '.join(m.phi_j_names)}.
    # The URDF's values {_list(s.phi_j)} m; the estimates start 20 % long.
    kinematic_parameters: [default]
    phi_j_initial: {_list(start)}    # [m]
    phi_j_lower: {_list(lo)}    # [m] 0.75x the URDF's
    phi_j_upper: {_list(hi)}    # [m] 1.25x
    # Link masses, times the URDF's: the widest box of 1 +- {MASS_WIDTHS} whose gravity
    # bound takes at most {DYNAMIC_SHARE:g} of every effort limit.
    mass_scale_initial: {max(MASS_START, s.mass_box[0])!r}
    mass_scale_lower: {s.mass_box[0]!r}
    mass_scale_upper: {s.mass_box[1]!r}
{friction}    friction_initial: [0.0]    # [N m]
    friction_lower: [0.0]    # [N m]
    friction_upper: [{float(fs_upper)!r}]    # [N m]
    # The point [m] the URDF's arm reaches at q = {_list(s.q_d)} rad.
    setpoint: {_list(s.setpoint)}
    # kp [N]: {KP_SHARE:g} of the largest Kp the bound allows with kv = 0.  kv [N m]: critical
    # damping of each joint under kp at the setpoint, with kv_i dt / M_ii between
    # {KV_FLOOR * KV_STEP_SHARE:g} and {KV_STEP_SHARE:g} (smallest M_ii over the poses tried:
    # {_list(s.M_ii)} kg m^2).
    kp: {_list(s.kp)}
    kv: {_list(s.kv)}
    epsilon: {START_GAINS['epsilon']!r}    # [1/(m s)] tune next (docs/tuning.md)
    gamma_dynamic: {_list(gamma)}    # [kg s^2] gravity, [N m] Fs
    gamma_kinematic: [{START_GAINS['gamma_kinematic']!r}]    # [m/N] one value for all
    # [N m] the URDF's <limit effort>.{bound}
    effort_limits: {_list(m.effort_limits)}
sim:
  ros__parameters:
    urdf_path: {urdf_arg}
    tip_link: {tip_link}
    tool_offset: {_list(tool)}    # [m]
    gravity: {float(gravity)!r}    # [m/s^2]
    initial_positions: {_list(s.q0)}    # [rad] away from singular poses
    initial_velocities: {_list(np.zeros(m.n))}    # [rad/s]
    # [N m] the URDF's <dynamics friction>: set your drives' static friction here.
    coulomb_friction: {_list(m.coulomb)}
    viscous_friction: {_list(np.zeros(m.n))}    # [N m s/rad]
    time_step: {float(s.dt)!r}    # [s]
"""


# The URDF from a running robot: `new_config topic:/robot_description` (docs/new_arm.md).
TOPIC_PREFIX = 'topic:'
TOPIC_TIMEOUT = 10.0    # [s] for robot_state_publisher's one transient-local message


def expand_xacro(path: str, mappings: dict) -> str:
    """Return the URDF text of the xacro file ``path``, its arguments set by ``mappings``."""
    import xacro        # here: only a .xacro input needs it
    try:
        return xacro.process_file(path, mappings=mappings).toprettyxml(indent='  ')
    except Exception as err:        # xacro raises its XacroException, expat's and OSError
        raise ConfigError('urdf', f"xacro cannot expand '{path}': {err}; give its arguments "
                          'as name:=value after the file') from None


def urdf_from_topic(topic: str, timeout: float) -> str:
    """
    Return the URDF that ``topic`` carries (std_msgs/String), read once.

    With the transient-local QoS robot_state_publisher offers it, so a message
    published long ago still arrives; ConfigError('urdf') after ``timeout`` seconds.
    """
    import rclpy        # here: only a topic input starts ROS
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    from ...nodes.topics import DESCRIPTION_QOS
    context = Context()
    rclpy.init(args=[], context=context)
    try:
        node = rclpy.create_node('new_config', context=context, start_parameter_services=False)
        received = []
        node.create_subscription(String, topic, received.append, DESCRIPTION_QOS)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + timeout
        while not received and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    if not received:
        raise ConfigError('urdf', f'no message on {topic} within {timeout:g} s (std_msgs/String, '
                          'transient local, as robot_state_publisher offers it); start the '
                          "robot's bringup on this ROS_DOMAIN_ID, or give its URDF file")
    return received[0].data


def urdf_input(source: str, mappings: list, urdf_out: str, force: bool = False) -> str:
    """
    Return the URDF file that new_config reads for ``source``.

    A URDF is read as it is; a '.xacro' file is expanded with ``mappings``
    ('name:=value' each), and 'topic:/robot_description' read from the topic, the
    URDF then written to ``urdf_out`` for the parameter file to name (not over an
    existing file unless ``force``).
    """
    pairs = [m.partition(':=') for m in mappings]
    bad = next((m for m, (name, sep, _) in zip(mappings, pairs) if not (name and sep)), None)
    if bad is not None:
        raise ConfigError('urdf', f"'{bad}' is not a xacro argument; write name:=value")
    if source.startswith(TOPIC_PREFIX):
        text = urdf_from_topic(source[len(TOPIC_PREFIX):], TOPIC_TIMEOUT)
    elif source.endswith('.xacro'):
        text = expand_xacro(source, {name: value for name, _, value in pairs})
    else:
        if mappings:
            raise ConfigError('urdf', f"name:=value arguments ('{mappings[0]}') are for a "
                              ".xacro file; '{source}' is read as a URDF")
        return source
    if os.path.exists(urdf_out) and not force:
        raise ConfigError('--output', f"'{urdf_out}', where the URDF of '{source}' goes, "
                          'exists; give another --output, or --force to overwrite it')
    with open(urdf_out, 'w', encoding='utf-8') as stream:
        stream.write(text)
    return urdf_out
