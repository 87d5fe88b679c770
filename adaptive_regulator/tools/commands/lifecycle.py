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
Show and change the lifecycle state of a managed node, as ``ros2 lifecycle`` does.

    lifecycle NODE get                 # the current state
    lifecycle NODE list                # the transitions available from it
    lifecycle NODE set TRANSITION      # configure, activate, deactivate, cleanup, shutdown

The pip route has no ``ros2 lifecycle``; this talks to the same services
(NODE/get_state, NODE/get_available_transitions, NODE/change_state).  Exit
code 1 if the node refuses the transition (its log says why), 2 if the node or
the transition is not there.
"""

import sys

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
import rclpy
from rclpy.executors import SingleThreadedExecutor

from ...nodes.arguments import Parser

TIMEOUT = 10.0  # [s] for the node's services to appear and to answer


def _call(node, executor, srv_type, name, request):
    """Return the response of one service call, or None if none came within TIMEOUT."""
    client = node.create_client(srv_type, name)
    if not client.wait_for_service(timeout_sec=TIMEOUT):
        return None
    future = client.call_async(request)
    executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
    return future.result()


def run(node, executor, target, command, transition=None):
    """
    Carry out one command against the managed node ``target``; return (exit code, text).

    ``node`` makes the calls, spun by ``executor``.
    """
    if command == 'get':
        reply = _call(node, executor, GetState, f'{target}/get_state', GetState.Request())
        if reply is None:
            return 2, f'no lifecycle node {target} (no {target}/get_state service)'
        state = reply.current_state
        return 0, f'{state.label} [{state.id}]'
    reply = _call(node, executor, GetAvailableTransitions,
                  f'{target}/get_available_transitions', GetAvailableTransitions.Request())
    if reply is None:
        return 2, f'no lifecycle node {target} (no {target}/get_available_transitions service)'
    available = {t.transition.label: t for t in reply.available_transitions}
    if command == 'list':
        return 0, '\n'.join(f'- {t.transition.label} [{t.transition.id}]: '
                            f'{t.start_state.label} -> {t.goal_state.label}'
                            for t in reply.available_transitions)
    if transition not in available:
        return 2, (f"'{transition}' is not available now; available: "
                   f'{", ".join(available) or "none"}')
    request = ChangeState.Request(transition=Transition(id=available[transition].transition.id))
    reply = _call(node, executor, ChangeState, f'{target}/change_state', request)
    if reply is None:
        return 1, f'{target}/change_state did not answer within {TIMEOUT} s'
    if not reply.success:
        return 1, f'{target} refused {transition} (its log says why)'
    code, state = run(node, executor, target, 'get')
    return code, f'{transition}: done, now {state}'


def main(argv=None):
    """Command-line entry point; returns the process exit code."""
    parser = Parser(prog='lifecycle', description=__doc__.split('\n\n')[0])
    parser.add_argument('node', help='the managed node, e.g. /regulator')
    parser.add_argument('command', choices=('get', 'list', 'set'))
    parser.add_argument('transition', nargs='?', help="with 'set': e.g. configure, activate")
    argv = ['lifecycle'] + (sys.argv[1:] if argv is None else list(argv))
    args = parser.parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    if (args.command == 'set') != (args.transition is not None):
        parser.error("a transition goes with 'set', and only with it")
    target = '/' + args.node.lstrip('/')
    rclpy.init(args=argv)
    node = rclpy.create_node('lifecycle_client', start_parameter_services=False)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        code, text = run(node, executor, target, args.command, args.transition)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(text, file=sys.stdout if code == 0 else sys.stderr)
    return code


if __name__ == '__main__':
    sys.exit(main())
