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
Reference simulation: the regulator on the analytic plant, no ROS involved.

    reference PARAMS.yaml [--duration S]
        [--summary OUT.json] [--trace OUT.csv] [--plot OUT.png]

Without output options it writes all three into a new folder under runs/
and prints that folder.  The loop per step (batch/loop.py): measure, adapt
over dt and compute tau (controller), hold tau for one plant step
(zero-order hold), as the lockstep DDS loop does.  Exit status 2: a bad input.
"""

import sys
import time

import numpy as np

from ..lib.run_figures import headline, summarize, write_outputs
from ..lib.runs import new_run_dir
from ..lib.scenario import load_scenario
from ..lib.true_plant import inertia_bounds
from ...batch.loop import reference_trace
from ...core.bounds import check_effort_limits, gain_conditions
from ...core.errors import ConfigError
from ...core.plant import PlanarPlant
from ...nodes.arguments import output_path, Parser, positive_float


def main(argv=None):
    """Command-line entry point; returns the process exit code."""
    parser = Parser(prog='reference',
                    description=__doc__.split('\n\n')[0])
    parser.add_argument('params', nargs='+',
                        help='parameter YAML with regulator: and sim: sections; later files '
                        'override earlier ones')
    parser.add_argument('--duration', type=positive_float, default=40.0, help='simulated time [s]')
    parser.add_argument('--summary', type=output_path, help='JSON summary path')
    parser.add_argument('--trace', type=output_path, help='CSV trace path')
    parser.add_argument('--plot', type=output_path, help='PNG plot path')
    parser.add_argument('--quiet', action='store_true', help='no progress lines')
    args = parser.parse_args(argv)
    try:
        setup = load_scenario(*args.params)
        config, plant = setup.config, setup.plant
        if not isinstance(plant, PlanarPlant):
            raise ConfigError('urdf_path', 'the reference simulation has only the analytic '
                              'planar plant; run a URDF arm with the PyBullet plant '
                              '(demo --config ...)')
        bound = check_effort_limits(config, setup.allow_exceeding_limits)
    except ConfigError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    if not (args.summary or args.trace or args.plot):
        run = new_run_dir('reference')
        args.summary, args.trace, args.plot = (str(run / f) for f in
                                               ('summary.json', 'trace.csv', 'plot.png'))
    print(f'a-priori per-joint torque bound [N m]: {np.round(bound, 2).tolist()}', file=sys.stderr)

    def progress(t, err, peak):
        print(f't = {t:6.1f} s   |e| = {err * 1000:9.3f} mm   peak |tau| = {peak:7.2f} N m',
              file=sys.stderr)

    start = time.perf_counter()
    trace = reference_trace(setup, args.duration, None if args.quiet else progress)
    wall = time.perf_counter() - start
    summary = summarize(trace, config)
    summary['wall_time_s'] = wall
    summary['gain_conditions'] = gain_conditions(config, inertia_bounds(plant))
    write_outputs(trace, summary, 'reference simulation: ' + ' + '.join(args.params),
                  args.summary, args.trace, args.plot)
    print(f'{headline(summary)}, {wall:.1f} s wall', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
