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

"""The one way every node here is run: init, build, spin until done or signalled, shut down."""

import os
import select
import signal
import sys
import threading
import time

import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

ACK_TIMEOUT = 5.0   # [s] at most, at exit, for reliable readers to acknowledge the last samples
# Fast DDS 2.14 (Jazzy) reads FASTRTPS_DEFAULT_PROFILES_FILE; FASTDDS_DEFAULT_PROFILES_FILE
# is the name Fast DDS 3 reads.
PROFILES = os.path.join(os.path.dirname(__file__), 'fastdds_profiles.xml')
# The same with UDPv4 on 127.0.0.1 as the only transport (docs/nodes.md, "A publish that blocks").
UDP_PROFILES = os.path.join(os.path.dirname(__file__), 'fastdds_udp_localhost.xml')
# Set by the commands that start nodes (tools/lib/processes.py): the pid of the run they
# belong to.  A node under `ros2 run` or a launch file has none and is not watched.
RUN_PID = 'ADAPTIVE_REGULATOR_RUN_PID'
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)    # each stops a node cleanly


def use_profiles():
    """
    Load the project's Fast DDS profiles in this process (call before rclpy.init).

    Readers hold their depth, not Fast DDS's 5000 samples; writers send a heartbeat
    every 0.1 s (nodes/fastdds_profiles.xml).  A profiles file set already is kept.
    """
    os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', PROFILES)


def wait_for_acks(node, timeout):
    """Wait, up to ``timeout`` in all, until reliable readers hold all that ``node`` published."""
    deadline = time.monotonic() + timeout
    for publisher in node.publishers:
        left = Duration(seconds=max(0.0, deadline - time.monotonic()))
        if not publisher.wait_for_all_acked(left):
            node.get_logger().warning(f'{publisher.topic_name}: a reliable reader did not '
                                      f'acknowledge every sample within {timeout} s')


def watch_run():
    """
    Send this process SIGTERM once the process named by RUN_PID has ended (none: no watch).

    So a node whose command was killed, even with SIGKILL, stops commanding and closes
    what it writes, as if stopped by the command (docs/safety.md).  The watch is a
    thread waiting on a pidfd of that process: it costs no CPU until then.
    """
    pid = os.environ.get(RUN_PID)
    if not pid or pid == str(os.getpid()):     # none, or a node in the run's own process
        return
    try:
        fd = os.pidfd_open(int(pid))
    except (ProcessLookupError, ValueError):    # already gone, or not a pid
        os.kill(os.getpid(), signal.SIGTERM)
        return

    def wait():
        select.select([fd], [], [])
        os.close(fd)
        os.kill(os.getpid(), signal.SIGTERM)
    threading.Thread(target=wait, daemon=True, name='run watch').start()


def spin_node(factory, name, args=None, drain=0.0):
    """
    Build the node with ``factory()`` and spin it; return the process exit code.

    The project's Fast DDS profiles are loaded first (use_profiles).

    A bad parameter (ValueError, rclpy ParameterException) or a parameter file
    that rcl cannot read is logged in one line and gives exit code 2.  The exit
    code is otherwise the node's ``exit_code`` attribute (default 0).  The node
    stops when its optional ``finished`` Future is done,
    or on SIGINT/SIGTERM/SIGHUP, or when the run that started it ends
    (watch_run); it then keeps handling what has already arrived for
    ``drain`` seconds, waits until reliable readers have acknowledged what it
    published (at most ACK_TIMEOUT: a writer that goes first takes the samples
    still to be resent with it), then destroy_node(), then rclpy.try_shutdown().
    Own signal handlers: rclpy's would invalidate the context while a callback
    may be publishing (RCLError at exit).  The EventsExecutor halves the CPU of
    the default one (docs/performance.md); in rclpy 7.1.6 its spin() without a
    timeout never runs timers, hence the loop with a timeout.
    """
    # Handlers first: a signal while the node is being built (a plant publishes state 0
    # from its constructor) still ends the process cleanly.
    stop = Future()
    for signum in SIGNALS:
        signal.signal(signum, lambda *_: stop.done() or stop.set_result(False))
    watch_run()
    use_profiles()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except rclpy_implementation.RCLError as err:    # rcl cannot read the arguments or a file
        print(f'[FATAL] [{name}]: not starting: {err}', file=sys.stderr, flush=True)
        return 2
    try:
        node = factory()
    except (ValueError, ParameterException) as err:
        rclpy.logging.get_logger(name).fatal(f'not starting: {err}')
        rclpy.try_shutdown()
        return 2
    finished = getattr(node, 'finished', None) or Future()
    stop.add_done_callback(lambda _: finished.done() or finished.set_result(False))
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok() and not finished.done():
            executor.spin_until_future_complete(finished, timeout_sec=1.0)
        if drain and rclpy.ok():
            executor.spin_until_future_complete(Future(), timeout_sec=drain)
        if rclpy.ok():
            wait_for_acks(node, ACK_TIMEOUT)
    except ExternalShutdownException:
        pass
    finally:
        code = getattr(node, 'exit_code', 0)
        node.destroy_node()
        rclpy.try_shutdown()
    return code
