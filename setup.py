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

"""ament_python package: `colcon build` on a ROS install, `pip install .` elsewhere."""

from glob import glob

from setuptools import setup

package_name = 'adaptive_regulator'

setup(
    name=package_name,
    version='0.2.0',
    packages=[package_name] + [f'{package_name}.{layer}' for layer in
                               ('core', 'params', 'compiled', 'nodes', 'batch', 'tools',
                                'tools.commands', 'tools.dev', 'tools.lib')] + ['sim_bridge'],
    package_data={f'{package_name}.nodes': ['fastdds_profiles.xml',
                                            'fastdds_udp_localhost.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.rviz')),
        ('share/' + package_name + '/config/ros2_control', glob('config/ros2_control/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='adaptive_regulator developers',
    maintainer_email='dev@adaptive-regulator.invalid',
    description='Adaptive regulation of amplitude-limited manipulators (Dixon 2007).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller = adaptive_regulator.nodes.regulator_node:main',
            'sim = sim_bridge.sim_node:main',
            'record = adaptive_regulator.nodes.recorder:main',
            'bag_recover = adaptive_regulator.tools.commands.bag_recover:main',
            'analyze = adaptive_regulator.tools.commands.analyze:main',
            'reference = adaptive_regulator.tools.commands.reference:main',
            'compare = adaptive_regulator.tools.commands.compare:main',
            'montecarlo = adaptive_regulator.tools.commands.montecarlo:main',
            'demo = adaptive_regulator.tools.commands.demo:main',
            'bench = adaptive_regulator.tools.dev.bench:main',
            'bound = adaptive_regulator.tools.commands.bound:main',
            'tune = adaptive_regulator.tools.commands.tune:main',
            'verdict = adaptive_regulator.tools.commands.verdict:main',
            'lifecycle = adaptive_regulator.tools.commands.lifecycle:main',
            'soak = adaptive_regulator.tools.dev.soak:main',
            'view = adaptive_regulator.tools.commands.view:main',
            'new_config = adaptive_regulator.tools.commands.new_config:main',
        ],
    },
)
