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
The a-priori torque bound of a parameter file, explained; offline, no robot.

    bound PARAMS.yaml [PARAMS.yaml ...]

Prints the per-joint bound of docs/design.md split into its parts (gravity and
friction from the phi box, the kinematic part per unit of ||Kp|| and with the
given Kp, the damping part kv) against effort_limits, the largest factor on
Kp that fits for the given kv, and for each joint over its limit the part
that breaks it and the fix, in numbers (core/bounds.py BoundBreakdown, the
same breakdown the controller's refusal at start-up gives).  Exit status 0
when the bound fits, 1 when it exceeds a limit, 2 on a bad file.
"""

import sys

import numpy as np
import pybullet

from ..lib import arm_setup
from ..lib.scenario import load_regulator
from ...core.bounds import bound_breakdown
from ...core.errors import ConfigError
from ...core.urdf_model import UrdfArm
from ...nodes.arguments import Parser


def damping(config, joints, dt):
    """Return the lines of the kv_i dt / M_ii rule for a URDF model (none for the others)."""
    if not isinstance(config.model, UrdfArm):
        return []
    inertias, ratios = arm_setup.damping_ratios(config.model, config.kv, dt)
    lines = [f"damping: kv_i dt / M_ii, dt = {dt:g} s (the sim section's time_step), M_ii "
             f'the smallest over {arm_setup.CANDIDATES} seeded poses; the sampled damping '
             'chatters as it nears 2', '',
             '| joint | M_ii [kg m^2] | kv [N m] | kv dt / M_ii |', '|---|---|---|---|']
    lines += [f'| {name} | {m:.4g} | {kv:.4g} | {r:.3g} |'
              for name, m, kv, r in zip(joints, inertias, config.kv, ratios)]
    over = [(name, m) for name, m, r in zip(joints, inertias, ratios)
            if r > arm_setup.KV_STEP_SHARE]
    lines += [''] + [f'  {name}: kv dt / M_ii above {arm_setup.KV_STEP_SHARE:g}; keep kv <= '
                     f'{arm_setup.KV_STEP_SHARE * m / dt:.3g}' for name, m in over]
    return lines


def describe(config, joints):
    """Return the report lines for ``config`` (joint names ``joints``)."""
    b = bound_breakdown(config)
    lines = [f'model {type(config.model).__name__}: n = {config.model.n} joints, '
             f'kp = {config.kp.tolist()} (||Kp|| = {b.kp_norm:.4g}), kv = {config.kv.tolist()}',
             ''] + b.table(joints) + ['']
    if b.limits is None:
        lines.append('no effort_limits: nothing to check against')
        return lines, b
    scale = b.kp_scale_max()
    if scale > 0:
        lines.append(f'largest Kp that fits with this kv: {scale:.4f} x kp = '
                     f'{np.round(scale * config.kp, 4).tolist()} (||Kp|| <= '
                     f'{scale * b.kp_norm:.4g}; limited by joint '
                     f'{b.limiting_joint() + 1})')
    else:
        lines.append('no Kp > 0 fits with this kv: the dynamic and damping parts alone reach '
                     'a limit')
    over = b.fixes()
    lines.append('the bound fits every effort limit' if not over else
                 f'{len(over)} joints over their limit:')
    lines += [f'  {line}' for line in over]
    return lines, b


def main(argv=None):
    """Command-line entry point; returns 0, 1 if the bound exceeds the limits, 2 for bad input."""
    parser = Parser(prog='bound', description=__doc__.split('\n\n')[0])
    parser.add_argument('params', nargs='+', help='parameter YAML with a regulator: section; '
                        'later files override earlier ones')
    args = parser.parse_args(argv)
    try:
        setup = load_regulator(*args.params)
    except ConfigError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    lines, breakdown = describe(setup.config, setup.joints)
    try:
        lines += [''] + damping(setup.config, setup.joints, setup.dt)
    except (ConfigError, pybullet.error) as err:
        lines += ['', f'damping: not checked ({err})']
    print('\n'.join(lines))
    return 1 if len(breakdown.over()) else 0


if __name__ == '__main__':
    sys.exit(main())
