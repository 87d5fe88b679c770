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
Summary, plot and trace of a recorded run, the same as the reference simulation's.

    analyze BAG PARAMS.yaml [PARAMS2.yaml ...] [--summary OUT.json] [--plot OUT.png]
        [--trace OUT.csv]

Without output options all three go into the bag's parent folder.  The bag is read
as tools/lib/bag_trace.py describes.  Exit status 2: an unreadable bag or a bad
parameter file.
"""

from pathlib import Path
import sys

from rosbags.highlevel import AnyReaderError

from ..lib.bag_trace import load_trace
from ..lib.run_figures import headline, summarize, write_outputs
from ..lib.scenario import load_scenario
from ..lib.true_plant import inertia_bounds
from ...core.bounds import gain_conditions
from ...nodes.arguments import output_path, Parser


def main(argv=None):
    """Command-line entry point; returns the process exit code."""
    parser = Parser(prog='analyze', description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('bag', help='rosbag2 folder (mcap or sqlite3)')
    parser.add_argument('params', nargs='+', help='parameter YAML with regulator: and sim: '
                        'sections (the true plant for V); later files override earlier ones')
    parser.add_argument('--summary', type=output_path, help='JSON summary path')
    parser.add_argument('--plot', type=output_path, help='PNG plot path')
    parser.add_argument('--trace', type=output_path, help='CSV trace path')
    args = parser.parse_args(argv)
    try:
        setup = load_scenario(*args.params)
        config, plant = setup.config, setup.plant
        trace = load_trace(args.bag, config, plant, setup.joints)
    except (ValueError, OSError, AnyReaderError) as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    if not (args.summary or args.trace or args.plot):
        folder = Path(args.bag).resolve().parent
        args.summary, args.trace, args.plot = (str(folder / f) for f in
                                               ('summary.json', 'trace.csv', 'plot.png'))
    summary = summarize(trace, config)
    summary['samples_dropped'] = trace['samples_dropped']
    summary['gain_conditions'] = gain_conditions(config, inertia_bounds(plant))
    write_outputs(trace, summary, f'recorded run: {args.bag}', args.summary, args.trace,
                  args.plot)
    print(f'{headline(summary)}, {summary["samples_dropped"]} samples dropped', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
