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
        [params_file:=F.yaml] [record:=true] [bag:=DIR] [discovery_range:=SUBNET] [rviz:=true]
        [use_sim:=false]

robot_state_publisher, when installed, turns the plant's URDF and /joint_states
into /tf; a static transform puts the URDF's root link in the task frame.
use_sim:=false starts the controller (and the recorder) without the plant, for a
robot whose ros2_control bringup publishes /joint_states and runs the effort
controller (docs/new_arm.md, "On the robot").

The constants below are plain data so that tests can read them without launch.
"""

import os
import time

PACKAGE = 'adaptive_regulator'
# (executable, node name); each node name is a section of the parameter file.
NODES = (('sim', 'sim'), ('controller', 'regulator'))
DEFAULT_PARAMS = 'config/paper_two_link.yaml'  # relative to the package's share directory
RECORDED_TOPICS = ('/joint_states', '/end_effector/pose', '/effort_controller/commands',
                   '/regulator/state', '/clock', '/diagnostics', '/regulator/markers',
                   '/sim/markers', '/robot_description')
RVIZ_CONFIG = 'config/regulation.rviz'  # relative to the package's share directory
TASK_FRAME = 'world'
DISCOVERY_RANGE = 'LOCALHOST'  # unless ROS_AUTOMATIC_DISCOVERY_RANGE or discovery_range say


def robot_state_publisher(context):
    """Return robot_state_publisher on the plant's URDF and the task frame's transform."""
    from adaptive_regulator.params.schema import PLANT_NODE, PLANT_PARAMS, resolve
    from adaptive_regulator.tools.lib.scenario import load_sections
    from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
    from launch.actions import LogInfo
    from launch_ros.actions import Node
    from sim_bridge.arm_urdf import robot_description, root_link
    try:
        get_package_share_directory('robot_state_publisher')
    except PackageNotFoundError:
        return [LogInfo(msg='robot_state_publisher is not installed: no /tf; the markers on '
                        '/regulator/markers and /sim/markers still show the arm')]
    sections = load_sections(context.launch_configurations['params_file'])
    values = resolve(PLANT_PARAMS, sections.get(PLANT_NODE, {}), PLANT_NODE)
    roll, pitch, yaw = (str(a) for a in values['camera_rpy'])
    return [
        Node(package='robot_state_publisher', executable='robot_state_publisher',
             output='screen', parameters=[{'robot_description': robot_description(values)}]),
        # The task frame is the camera's: p_task = R(camera_rpy) p_base.
        Node(package='tf2_ros', executable='static_transform_publisher', output='screen',
             arguments=['--frame-id', TASK_FRAME, '--child-frame-id', root_link(values),
                        '--roll', roll, '--pitch', pitch, '--yaw', yaw]),
    ]


def generate_launch_description():
    """Return the plant, the regulator and, with record:=true, ros2 bag record."""
    from ament_index_python.packages import get_package_share_directory
    from launch import LaunchDescription
    from launch.actions import (DeclareLaunchArgument, ExecuteProcess, OpaqueFunction,
                                SetEnvironmentVariable)
    from launch.conditions import IfCondition, UnlessCondition
    from launch.substitutions import EnvironmentVariable, LaunchConfiguration
    from launch_ros.actions import Node

    params_file, recording = LaunchConfiguration('params_file'), LaunchConfiguration('record')
    # use_sim:=false: no plant and no /tf from its URDF; the robot's bringup gives both.
    simulated = {'condition': IfCondition(LaunchConfiguration('use_sim'))}
    nodes = []
    for executable, name in NODES:
        # Recorded, the controller keeps a ~/state record per update, which `analyze`
        # needs (state_rate 0, docs/recording.md); otherwise the file's state_rate holds.
        variants = [(simulated, [])] if executable != 'controller' else [
            ({'condition': UnlessCondition(recording)}, []),
            ({'condition': IfCondition(recording)}, [{'state_rate': 0.0}])]
        nodes += [Node(package=PACKAGE, executable=executable, name=name, output='screen',
                       parameters=[params_file, *extra], **condition)
                  for condition, extra in variants]
    record = ExecuteProcess(
        cmd=['ros2', 'bag', 'record', '-o', LaunchConfiguration('bag'), *RECORDED_TOPICS],
        output='screen', condition=IfCondition(recording))
    share = get_package_share_directory(PACKAGE)
    rviz = ExecuteProcess(cmd=['rviz2', '-d', os.path.join(share, RVIZ_CONFIG)], output='screen',
                          condition=IfCondition(LaunchConfiguration('rviz')))
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file', description='Parameter file with regulator: and sim: sections.',
            default_value=os.path.join(share, DEFAULT_PARAMS)),
        DeclareLaunchArgument('use_sim', default_value='true',
                              description='Start the PyBullet plant; false: the controller '
                              'drives a robot (its ros2_control effort_controller).'),
        DeclareLaunchArgument('rviz', default_value='false',
                              description='Start RViz with the shipped view.'),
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
        OpaqueFunction(function=robot_state_publisher, **simulated),
        record,
        rviz,
    ])
