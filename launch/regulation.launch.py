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
Start the plant and the regulator with one parameter file; optionally record a bag.

Full ROS 2 installs only (launch and launch_ros are not on PyPI):

    ros2 launch adaptive_regulator regulation.launch.py \
        [params_file:=F.yaml] [record:=true] [bag:=DIR] [discovery_range:=SUBNET]

The constants below are plain data so that tests can read them without launch.
"""

import os
import time

PACKAGE = 'adaptive_regulator'
# (executable, node name); each node name is a section of the parameter file.
NODES = (('sim', 'sim'), ('controller', 'regulator'))
DEFAULT_PARAMS = 'config/paper_two_link.yaml'  # relative to the package's share directory
RECORDED_TOPICS = ('/joint_states', '/end_effector/pose', '/effort_controller/commands',
                   '/regulator/state', '/clock', '/diagnostics')
DISCOVERY_RANGE = 'LOCALHOST'  # unless ROS_AUTOMATIC_DISCOVERY_RANGE or discovery_range say


def generate_launch_description():
    """Return the plant, the regulator and, with record:=true, ros2 bag record."""
    from ament_index_python.packages import get_package_share_directory
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, ExecuteProcess, SetEnvironmentVariable
    from launch.conditions import IfCondition
    from launch.substitutions import EnvironmentVariable, LaunchConfiguration
    from launch_ros.actions import Node

    params_file = LaunchConfiguration('params_file')
    nodes = [Node(package=PACKAGE, executable=executable, name=name, output='screen',
                  parameters=[params_file]) for executable, name in NODES]
    record = ExecuteProcess(
        cmd=['ros2', 'bag', 'record', '-o', LaunchConfiguration('bag'), *RECORDED_TOPICS],
        output='screen', condition=IfCondition(LaunchConfiguration('record')))
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file', description='Parameter file with regulator: and sim: sections.',
            default_value=os.path.join(get_package_share_directory(PACKAGE), DEFAULT_PARAMS)),
        DeclareLaunchArgument('record', default_value='false',
                              description='Record the loop with ros2 bag record.'),
        DeclareLaunchArgument('bag', default_value=time.strftime('regulation_%Y_%m_%d-%H_%M_%S'),
                              description='Output directory of the bag (must not exist).'),
        DeclareLaunchArgument(
            'discovery_range', description='ROS_AUTOMATIC_DISCOVERY_RANGE for all processes.',
            default_value=EnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE',
                                              default_value=DISCOVERY_RANGE)),
        SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE',
                               LaunchConfiguration('discovery_range')),
        *nodes,
        record,
    ])
