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
Serve a running loop to the Foxglove app over its WebSocket protocol (docs/live_view.md).

    view [--port PORT] [--host HOST] [--config A.yaml [B.yaml ...]] [--full-rate]
         [--ros-args ...]

Joins the loop's domain (ROS_DOMAIN_ID) as an ordinary ROS node, the view of
tools/lib/live_view.py, and serves until SIGINT or SIGTERM.  The parameter files
give the task frame, the camera's rotation and the estimates' boxes.  Exit
status: 0; 2 for a bad input (a parameter file, a port that is taken).
"""

import os
import sys

from rclpy.utilities import remove_ros_args

from ..lib.live_view import PORT, ViewNode
from ..lib.scenario import find_config, load_scenario, load_sections
from ...core.errors import ConfigError
from ...nodes.arguments import Parser, port_or_any
from ...nodes.spin import spin_node
from ...params.schema import CONTROLLER_NODE, CONTROLLER_PARAMS, PLANT_NODE, PLANT_PARAMS, resolve

NICE = 10           # the view's niceness, meant to let the loop go first (docs/live_view.md)


def make_parser():
    """Return the command's argument parser: the options before --ros-args."""
    out = Parser(prog='view', description=__doc__.split('\n\n')[0].strip())
    out.add_argument('--port', type=port_or_any, default=PORT,
                     help=f'WebSocket port (default: {PORT}; 0: any free one)')
    out.add_argument('--host', default='127.0.0.1',
                     help='address to serve on (default: 127.0.0.1; 0.0.0.0 for the app '
                     'on another machine)')
    out.add_argument('--config', nargs='+', metavar='YAML',
                     help="the loop's parameter files: the task frame, the camera's "
                     'rotation and the boxes (default: frame world, no rotation, no boxes)')
    out.add_argument('--full-rate', action='store_true',
                     help="read the loop's 1 kHz topics, not their /monitor copies: for "
                     'nodes that publish none (monitor_rate 0, another plant); it slows a '
                     'loop on the same cores (docs/live_view.md)')
    return out


def build(args):
    """Return ViewNode's keyword arguments; ConfigError for a bad parameter file."""
    kwargs = {'port': args.port, 'host': args.host, 'full_rate': args.full_rate}
    if args.config:
        paths = [find_config(path) for path in args.config]
        sections = load_sections(*paths)
        kwargs['config'] = load_scenario(*paths).config
        kwargs['frame'] = resolve(CONTROLLER_PARAMS, sections[CONTROLLER_NODE],
                                  CONTROLLER_NODE)['task_frame']
        kwargs['camera_rpy'] = resolve(PLANT_PARAMS, sections[PLANT_NODE],
                                       PLANT_NODE)['camera_rpy']
    return kwargs


def main(argv=None):
    """Serve until SIGINT or SIGTERM; return the exit code (2: a bad input)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = make_parser().parse_args(remove_ros_args(['view', *argv])[1:])
    try:
        kwargs = build(args)
    except ConfigError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    os.nice(NICE)       # before any thread starts (DDS, the server): Linux nices per thread
    return spin_node(lambda: ViewNode(**kwargs), 'view', ['view', *argv])


if __name__ == '__main__':
    sys.exit(main())
