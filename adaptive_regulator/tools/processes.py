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

import os


def private_env(domain):
    """
    Return this process's environment on ROS_DOMAIN_ID ``domain``, discovery on localhost only.

    For the processes a command starts (demo, bench): they see no other ROS
    user on the machine; PYTHONUNBUFFERED so that their logs arrive line by line.
    """
    return {**os.environ, 'ROS_DOMAIN_ID': str(domain),
            'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'PYTHONUNBUFFERED': '1'}
