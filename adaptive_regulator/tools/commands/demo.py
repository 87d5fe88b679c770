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
The main demo: plant and controller as two processes over DDS, recorded, then analysed.

    demo [--config A.yaml [B.yaml ...]] [--duration S] [--mode lockstep|realtime]
        [--rate HZ] [--storage mcap|sqlite3] [--domain-id N] [--view [PORT]]

Runs on a private ROS_DOMAIN_ID with localhost-only discovery.  The
recorder starts first, then the controller, then the plant in lockstep,
which waits until the controller and the recorder both subscribe.  When the
plant's simulated duration is over, the bag is read back and the summary,
trace and plot are written into a new folder under runs/ (tools/lib/dds_run.py
starts and stops the processes).  With --view, the live view (the `view`
command) serves the run to the Foxglove app from its start.  Exit status: 0; 1
for a failed run (a process that died, a timeout, a lockstep pairing that
slipped); 2 for a bad input.
"""

import subprocess
import sys
import time

from ..lib.bag_trace import load_trace
from ..lib.dds_run import mode_args, plant_diagnostics, run_demo
from ..lib.live_view import PORT
from ..lib.processes import claim_domain
from ..lib.run_figures import headline, summarize, write_outputs
from ..lib.runs import new_run_dir
from ..lib.scenario import find_config, load_scenario
from ..lib.signals import stops_cleanly
from ...core.bounds import check_effort_limits
from ...core.errors import ConfigError
from ...nodes.arguments import domain_id, Parser, port, positive_float


@stops_cleanly
def main(argv=None):
    """Command-line entry point; returns the process exit code."""
    parser = Parser(prog='demo',
                    description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--config', nargs='+', default=['config/paper_two_link.yaml'],
                        help='parameter YAML files (later ones override earlier ones)')
    parser.add_argument('--duration', type=positive_float, default=40.0, help='simulated time [s]')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    parser.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep',
                        help="the plant's mode: lockstep (reproducible) or realtime (paced to "
                        'the wall clock, as on hardware)')
    parser.add_argument('--rate', type=positive_float, metavar='HZ',
                        help='plant and pose rate [Hz] (default: the time_step of the YAML)')
    parser.add_argument('--domain-id', type=domain_id,
                        help='ROS_DOMAIN_ID to use (default: one that no other demo, bench '
                        'or test run here has claimed)')
    parser.add_argument('--view', type=port, nargs='?', const=PORT, metavar='PORT',
                        help=f'serve the run live to the Foxglove app on ws://localhost:PORT '
                        f'(default {PORT}; docs/live_view.md)')
    args = parser.parse_args(argv)
    if args.domain_id is None:
        args.domain_id, _claim = claim_domain()     # held until this process exits
    try:
        args.config = [find_config(path) for path in args.config]
        setup = load_scenario(*args.config)
        config, plant = setup.config, setup.plant
        check_effort_limits(config, setup.allow_exceeding_limits)   # as the controller will
    except ConfigError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    run = new_run_dir('demo')
    print(f'domain {args.domain_id}, localhost only; {args.duration} s simulated', flush=True)
    start = time.perf_counter()
    try:
        bag = run_demo(args.config, args.duration, run, args.domain_id, args.storage,
                       timeout=60 + 20 * args.duration, plant_args=mode_args(args.mode, args.rate),
                       view=args.view)
    except (RuntimeError, subprocess.TimeoutExpired) as err:
        print(f'error: {err}', file=sys.stderr)
        return 1
    wall = time.perf_counter() - start
    trace = load_trace(bag, config, plant)
    summary = summarize(trace, config)
    summary.update(wall_time_s=wall, samples_dropped=trace['samples_dropped'], bag=str(bag),
                   mode=args.mode, plant_diagnostics=plant_diagnostics(bag))
    write_outputs(trace, summary, 'DDS loop: ' + ' + '.join(args.config), run / 'summary.json',
                  run / 'trace.csv', run / 'plot.png')
    print(f'{headline(summary)}; {wall:.1f} s wall')
    diag = summary['plant_diagnostics']
    if diag:
        print(f"plant at its last report (step {diag['step']:.0f}): "
              f"{diag['lockstep_timeouts']:.0f} lockstep timeouts, {diag['missed_periods']:.0f} "
              f"missed periods, {diag['zero_effort_steps']:.0f} zero-effort steps; "
              f"{summary['skipped_states']} states the controller skipped")
    print(f'outputs: {run.resolve()}')
    if args.mode == 'lockstep' and (summary['answer_lag_steps_nonzero']
                                    or not summary['answer_lags_checked']):
        print(f"error: the lockstep pairing slipped: {summary['answer_lag_steps_nonzero']} of "
              f"{summary['answer_lags_checked']} states were answered late (at most "
              f"{summary['answer_lag_steps_max']} steps); see docs/nodes.md, 'Modes'",
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
