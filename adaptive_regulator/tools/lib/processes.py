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

"""The environment of the ROS processes that the tools start (demo, bench, bench --profile)."""

import fcntl
import os
import random
import tempfile

from ...nodes.spin import PROFILES, RUN_PID, UDP_PROFILES

DOMAINS = range(1, 102)     # the ROS_DOMAIN_IDs that are safe on Linux with default ports
_CLAIMS = []                # the lock files of this process's claims (claim_fds)


def claim_domain():
    """
    Return (domain id, lock file) of a ROS_DOMAIN_ID that no other claimant here holds.

    The claim is an exclusive flock on a file per domain, held while the returned file
    stays open: concurrent demos, benches and test runs on one machine never share a
    domain.  The processes started with claim_fds() hold it too, so a domain stays
    claimed until the last process of the run has ended.  Raises RuntimeError when
    all are taken.
    """
    for domain in random.sample(DOMAINS, len(DOMAINS)):
        lock = open(os.path.join(tempfile.gettempdir(),
                                 f'adaptive_regulator-domain-{domain}.lock'), 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        _CLAIMS.append(lock)
        return domain, lock
    raise RuntimeError(f'every ROS_DOMAIN_ID in {DOMAINS} is claimed by another run here')


def claim_fds():
    """
    Return the file descriptors of this process's open claims, for Popen's ``pass_fds``.

    An flock belongs to the open file, which a child given its descriptor shares: the
    claim then ends only when the claimant and every such child have ended.
    """
    return tuple(lock.fileno() for lock in _CLAIMS if not lock.closed)


TRANSPORTS = ('udp', 'shm+udp')     # the first is the default


def private_env(domain, transport=TRANSPORTS[0]):
    """
    Return this process's environment on ROS_DOMAIN_ID ``domain``, discovery on localhost only.

    For the processes a command starts (demo, bench) and the tests: they see no
    other ROS user on the machine; PYTHONUNBUFFERED so that their logs arrive line
    by line; RUN_PID this process, so that a node stops once it has ended
    (nodes/spin.py, watch_run).  ``transport`` 'udp' (the default): UDPv4 on 127.0.0.1 alone, from
    nodes/fastdds_udp_localhost.xml, with the range SYSTEM_DEFAULT that keeps it;
    'shm+udp': the project's profile and the range LOCALHOST, under which
    rmw_fastrtps sets shared memory and UDPv4 itself (docs/nodes.md, "A publish
    that blocks", for the A/B that chose UDP).
    """
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain), 'PYTHONUNBUFFERED': '1',
           RUN_PID: str(os.getpid())}
    if transport == 'udp':
        env.update(FASTRTPS_DEFAULT_PROFILES_FILE=UDP_PROFILES,
                   ROS_AUTOMATIC_DISCOVERY_RANGE='SYSTEM_DEFAULT')
    else:
        env.update(FASTRTPS_DEFAULT_PROFILES_FILE=PROFILES,
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return env
