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
Controller kills against a real-time plant, per Fast DDS transport; prints the figures.

    python -m adaptive_regulator.tools.dev.kill_ab [--blocks B] [--kills K]
        [--transports udp shm+udp] [--config PARAMS.yaml]

Each block starts a real-time plant and a controller on a private domain, with
one of two transport settings (processes.private_env): 'udp', what demo, bench
and the tests use (nodes/fastdds_udp_localhost.xml, UDPv4 on 127.0.0.1 alone,
with the range SYSTEM_DEFAULT so that rmw_fastrtps keeps it), or 'shm+udp': the
project's profile and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, under which
rmw_fastrtps sets shared memory and UDPv4 on localhost itself, whatever
FASTDDS_BUILTIN_TRANSPORTS or the profile say (what the launch file gives the nodes).
Then K times: SIGKILL the controller, restart it, and measure the
time from the restart to its first command and the plant's longest publish in
the cycle (its /diagnostics `longest_publish_ms`, docs/nodes.md#sim).  Blocks
alternate the transports, so both see the same machine.  Printed: per
transport the kills, the longest publish (max, p99, median) and the time to
control again (max, p99, median), as a Markdown table (docs/nodes.md, "A
publish that blocks").
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from ..lib.processes import claim_domain, private_env, TRANSPORTS

SETTLE = 1.5        # [s] after the first command: the plant's next reports cover the kill
KILLED = 0.3        # [s] the plant publishes to the dead reader's port before the restart
START_TIMEOUT = 60.0
BLOCKED_MS = 50.0   # a longer publish counts as blocked (issue goal: never)


def _child(transport, kills, config):
    """Run one block in this process (rclpy here); print one JSON line per kill."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64MultiArray
    from ...nodes import topics
    from ...nodes.spin import use_profiles
    use_profiles()
    rclpy.init()
    node = rclpy.create_node('kill_ab')
    seen = {'command': 0.0, 'publish': []}
    node.create_subscription(Float64MultiArray, topics.COMMANDS,
                             lambda _: seen.__setitem__('command', time.monotonic()),
                             topics.SENSOR_QOS)

    def on_diagnostics(msg):
        for status in msg.status:
            for kv in status.values:
                if kv.key == 'longest_publish_ms':
                    seen['publish'].append((time.monotonic(), float(kv.value)))
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, 10)
    env = dict(os.environ)

    def start(module, *extra):
        return subprocess.Popen([sys.executable, '-m', module, '--ros-args', '--params-file',
                                 config, *extra], env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.STDOUT, start_new_session=True)

    def spin_until(predicate, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not predicate():
            rclpy.spin_once(node, timeout_sec=0.01)
        return predicate()
    plant = start('sim_bridge.sim_node', '-p', 'mode:=realtime')
    controller = start('adaptive_regulator.nodes.regulator_node')
    try:
        if not spin_until(lambda: seen['command'] > 0, START_TIMEOUT):
            raise RuntimeError('no command within the start-up timeout')
        for _ in range(kills):
            controller.kill()
            controller.wait()
            killed = time.monotonic()
            spin_until(lambda: False, KILLED)
            restarted = time.monotonic()
            controller = start('adaptive_regulator.nodes.regulator_node')
            back = spin_until(lambda: seen['command'] > restarted, START_TIMEOUT)
            commanded = seen['command']
            spin_until(lambda: False, SETTLE)
            publish = max((ms for t, ms in seen['publish'] if t > killed), default=float('nan'))
            print(json.dumps({'transport': transport,
                              'control_again_s': commanded - restarted if back else None,
                              'longest_publish_ms': publish}), flush=True)
    finally:
        for proc in (controller, plant):
            proc.kill()
            proc.wait()
        node.destroy_node()
        rclpy.try_shutdown()


def _figures(values):
    values = np.asarray([v for v in values if v is not None and np.isfinite(v)])
    if not values.size:
        return 'n/a'
    return (f'{values.max():.1f} / {np.percentile(values, 99):.1f} / '
            f'{np.median(values):.1f}')


def main(argv=None):
    """Command-line entry point; prints the table, returns 0 (1 if a restart never controlled)."""
    parser = argparse.ArgumentParser(prog='kill_ab', description=__doc__.split('\n\n')[0])
    parser.add_argument('--blocks', type=int, default=4, help='blocks per transport')
    parser.add_argument('--kills', type=int, default=25, help='kills per block')
    parser.add_argument('--transports', nargs='+', default=list(TRANSPORTS),
                        choices=TRANSPORTS)
    parser.add_argument('--config', default='config/paper_two_link.yaml')
    parser.add_argument('--child', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _child(args.child, args.kills, args.config)
        return 0
    rows, folder = [], tempfile.mkdtemp(prefix='kill_ab-')
    for block in range(args.blocks):
        for transport in args.transports:
            domain, lock = claim_domain()
            env = private_env(domain, transport)
            started = time.monotonic()
            done = subprocess.run([sys.executable, '-m', __spec__.name, '--child', transport,
                                   '--kills', str(args.kills), '--config', args.config],
                                  env=env, capture_output=True, text=True)
            lock.close()
            got = [json.loads(line) for line in done.stdout.splitlines()
                   if line.startswith('{')]
            rows += got
            print(f'block {block + 1}/{args.blocks} {transport}: {len(got)} kills in '
                  f'{time.monotonic() - started:.0f} s (exit {done.returncode})', flush=True)
            if done.returncode:
                print(done.stderr[-1500:], file=sys.stderr)
    with open(os.path.join(folder, 'kills.jsonl'), 'w', encoding='utf-8') as stream:
        stream.writelines(json.dumps(row) + '\n' for row in rows)
    print(f'per kill: {folder}/kills.jsonl')
    print(f'\n| transport | kills | longest publish [ms] max / p99 / median | publish > '
          f'{BLOCKED_MS:g} ms | control again [s] max / p99 / median | never |')
    print('|---|---|---|---|---|---|')
    never = 0
    for transport in args.transports:
        mine = [r for r in rows if r['transport'] == transport]
        lost = sum(r['control_again_s'] is None for r in mine)
        never += lost
        blocked = sum(r['longest_publish_ms'] > BLOCKED_MS for r in mine)
        print(f'| {transport} | {len(mine)} | {_figures(r["longest_publish_ms"] for r in mine)} '
              f'| {blocked} | {_figures(r["control_again_s"] for r in mine)} | {lost} |')
    return 1 if never else 0


if __name__ == '__main__':
    sys.exit(main())
