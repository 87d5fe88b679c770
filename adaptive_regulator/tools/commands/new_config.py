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
Write a first parameter file for both nodes from an arm's URDF.

    new_config URDF [NAME:=VALUE ...] --tip LINK [--base LINK] [--tool X Y Z]
        [--friction FS] [--gravity G] [--time-step DT | --rate HZ] [--seed S]
        [--output FILE] [--force]

URDF is a .urdf file, a .xacro file (expanded with the NAME:=VALUE arguments), or
topic:/robot_description (the running robot's, read once); the last two are
written beside the output as a .urdf file, which the parameter file names.

The file holds the joints, the URDF's effort limits, the phi_J entries in order
with a box around the URDF's values, the link-mass box, the static-friction box,
a start pose away from singular poses, a setpoint the arm reaches, and gains
that the a-priori bound accepts (tools/lib/arm_setup.py, docs/new_arm.md).  A
URDF the model cannot hold (a prismatic joint, a side branch between the base
and the tip, a joint without <limit effort>, fewer joints than the task space's
three axes) is refused with one line, and so are effort limits that even the
narrowest link-mass box leaves too little of (unless --force); a short passive
PyBullet run warns when the arm cannot be simulated at the time step.  Exit status
2: a bad input; the file is then not written.
"""

import os
import shutil
import sys
import tempfile

import numpy as np
import pybullet

from ..lib import arm_setup
from ..lib.scenario import load_scenario
from ...core.bounds import check_effort_limits
from ...core.errors import ConfigError
from ...nodes.arguments import (finite_float, non_negative_float, non_negative_int,
                                output_path, Parser, positive_float)
from ...params.build import urdf_file


def parser():
    """Return the argument parser."""
    p = Parser(prog='new_config', description=__doc__.split('\n\n')[0])
    p.add_argument('urdf', help="the arm's URDF; 'pybullet_data/...' is read inside the "
                   'pybullet_data package; a .xacro file is expanded; '
                   f"'{arm_setup.TOPIC_PREFIX}/robot_description' reads the running robot's")
    p.add_argument('mappings', nargs='*', metavar='NAME:=VALUE',
                   help="a .xacro file's arguments")
    p.add_argument('--tip', required=True, help='the link whose frame carries the end effector')
    p.add_argument('--base', default='', help='the link the task space is fixed to (default: '
                   "the URDF's root link)")
    p.add_argument('--tool', type=finite_float, nargs=3, default=[0.0, 0.0, 0.0],
                   metavar=('X', 'Y', 'Z'), help='the end-effector point in the tip frame [m]')
    p.add_argument('--friction', type=non_negative_float, default=None, metavar='FS',
                   help='upper end of the static-friction box [N m], every joint; 0: off '
                   "(default: 1.5x the URDF's largest <dynamics friction>, off without one)")
    p.add_argument('--gravity', type=non_negative_float, default=9.81,
                   help='g along -z of the base [m/s^2]')
    step = p.add_mutually_exclusive_group()
    step.add_argument('--time-step', type=positive_float, default=0.001,
                      help="the plant's step [s]; on a robot its control period")
    step.add_argument('--rate', type=positive_float, default=None, metavar='HZ',
                      help="the robot's control rate, its /joint_states rate [Hz]: "
                      'time_step = 1 / HZ, which the damping rule assumes')
    p.add_argument('--seed', type=non_negative_int, default=0, help='seed of the poses tried')
    p.add_argument('--output', type=output_path, default=None,
                   help="the file to write (default: the URDF's name with .yaml)")
    p.add_argument('--force', action='store_true', help='write the file even if --output '
                   'exists (it is overwritten) or no link-mass box keeps the rule of '
                   'docs/new_arm.md (with a warning)')
    return p


def _check_args(args):
    if args.rate is not None:
        if not 10.0 <= args.rate <= 1e6:
            raise ConfigError('--rate', f'expected a rate in [10, 1e+06] Hz (time_step 1 / HZ '
                              f'in [1e-06, 0.1] s), got {args.rate}')
        args.time_step = 1.0 / args.rate
    if not 1e-6 <= args.time_step <= 0.1:
        raise ConfigError('--time-step', f'expected a step in [1e-06, 0.1] s, got '
                          f'{args.time_step}')


def build(args):
    """Return (ArmSetup, Chain, base link, friction box top, warning or '') for ``args``."""
    path = urdf_file(args.urdf)
    robot = arm_setup.read_robot(path)
    chain = arm_setup.chain_masses(robot, args.base, args.tip)
    base = args.base or chain.root
    model = arm_setup.load_model(path, base, args.tip, args.tool, args.gravity, False)
    fs_upper = args.friction if args.friction is not None else \
        float(f'{1.5 * model.coulomb.max():.3g}')
    if fs_upper > 0:
        model = arm_setup.load_model(path, base, args.tip, args.tool, args.gravity, True)
    unlimited = [name for name, limit in zip(model.joint_names, model.effort_limits)
                 if not np.isfinite(limit)]
    if unlimited:
        raise ConfigError('urdf', f"joint '{unlimited[0]}' has no <limit effort>: the a-priori "
                          "bound is checked against the drives' limits; add them to the URDF")

    arm = arm_setup.plant_arm(model, np.zeros(model.n), args.time_step, '--base')
    try:
        setup = arm_setup.ArmSetup(model, robot, arm, args.time_step, args.seed)
    finally:
        arm.close()
    arm = arm_setup.plant_arm(model, setup.q0, args.time_step, '--base')
    try:
        failed = arm_setup.passive_run(arm, args.time_step)
    finally:
        arm.close()
    warning = '' if failed is None else (
        f'PyBullet cannot simulate this arm at time_step {args.time_step:g} s: after '
        f'{failed[0]:.3f} s of a passive run from the start pose, {failed[1]}')
    return setup, chain, base, fs_upper, warning


def write(args, setup, chain, base, fs_upper, output):
    """Choose the gains on a draft, check the final file, then copy it to ``output``."""
    urdf = args.urdf if str(args.urdf).startswith('pybullet_data/') else \
        os.path.abspath(args.urdf)
    source = 'new_config ' + ' '.join(sys.argv[1:]) if sys.argv[1:] else 'new_config'
    with tempfile.TemporaryDirectory() as tmp:
        draft = os.path.join(tmp, 'draft.yaml')

        def render():
            with open(draft, 'w', encoding='utf-8') as stream:
                stream.write(arm_setup.config_text(setup, urdf, base, args.tip, args.tool,
                                                   args.gravity, fs_upper, chain, source))
            return load_scenario(draft).config    # read as the tools and nodes read it
        for width in arm_setup.MASS_WIDTHS:
            setup.mass_box = (1.0 - width, 1.0 + width)
            config = render()
            if setup.dynamic_share(config) <= arm_setup.DYNAMIC_SHARE:
                break
        breach = setup.mass_box_breach(config)
        if breach and not args.force:       # above 100 %, gains() refuses even with --force
            raise ConfigError('effort_limits', breach + ('; --force writes the file anyway'
                                                         if setup.dynamic_share(config) < 1
                                                         else ''))
        setup.gains(config)
        config = render()
        check_effort_limits(config)
        shutil.copyfile(draft, output)             # only a file that passed
    return config, breach


def default_output(source):
    """Return the output of ``source`` without --output: its name with .yaml, in this folder."""
    if source.startswith(arm_setup.TOPIC_PREFIX):
        return 'robot.yaml'
    name = os.path.basename(source).removesuffix('.xacro')
    return f'{os.path.splitext(name)[0]}.yaml'


def main(argv=None):
    """Command-line entry point; returns 0, or 2 for a bad input."""
    # Intermixed: xacro arguments may follow the options (URDF --tip T NAME:=VALUE).
    args = parser().parse_intermixed_args(argv)
    try:
        _check_args(args)
        output = args.output or default_output(args.urdf)
        if os.path.exists(output) and not args.force:
            raise ConfigError('--output', f"'{output}' exists; give another --output, or "
                              '--force to overwrite it')
        args.urdf = arm_setup.urdf_input(args.urdf, args.mappings,
                                         os.path.splitext(output)[0] + '.urdf', args.force)
        setup, chain, base, fs_upper, warning = build(args)
        config, breach = write(args, setup, chain, base, fs_upper, output)
    except (ConfigError, pybullet.error) as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    model = config.model
    print(f'{model.n} joints from {base} to {args.tip}: {", ".join(model.joint_names)}')
    print(f'phi_J ({len(model.phi_j_names)}): {", ".join(model.phi_j_names)}')
    print(f'phi ({len(model.phi_names)}): {len(model.phi_names) - model.friction * model.n} '
          f'gravity{f" + {model.n} static friction" if model.friction else ""}')
    print(f"link masses in [{setup.mass_box[0]:g}, {setup.mass_box[1]:g}] x the URDF's; "
          f'gravity and friction take at most {100 * setup.dynamic_share(config):.0f} % of a '
          "joint's effort limit")
    if chain.beyond_tip > 0:
        print(f'note: {chain.beyond_tip:g} kg below {args.tip} count as part of it, their '
              'joints held at 0')
    print(f'kp {config.kp.tolist()} N, kv {config.kv.tolist()} N m; a-priori bound '
          f'{np.round(setup.breakdown.total, 2).tolist()} N m within effort_limits '
          f'{config.effort_limits.tolist()} N m')
    for text in (warning, breach):
        if text:
            print(f'warning: {text}', file=sys.stderr)
    print(f'wrote {output}; next: bound {output}; tune {output}; '
          f'demo --config {output} --duration 10')
    return 0


if __name__ == '__main__':
    sys.exit(main())
