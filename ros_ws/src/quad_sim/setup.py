"""ament_python package quad_sim; also installs with pip (data_files carry the ament index)."""

from glob import glob

from setuptools import find_packages
from setuptools import setup

package_name = 'quad_sim'
NODES = ['sim_node', 'path_node', 'lidar_node', 'policy_node', 'recorder_node', 'viewer_node',
         'replay',
         'report', 'reindex', 'twin']

setup(
    name=package_name,
    version='0.5.0',
    packages=find_packages(exclude=['test']),
    package_data={'quad_sim': ['profiles/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        # ros2 run looks in <prefix>/lib/<package>; pip puts console scripts in bin/, so the
        # executables there come as data files (links to bin/_entry, copied as files).
        ('lib/' + package_name, ['bin/' + n for n in NODES]),
    ],
    # quad_policy as package.xml has it: the shipped policy is every entry point's default.
    install_requires=['setuptools', 'numpy', 'numba', 'pyyaml', 'matplotlib', 'mcap',
                      'foxglove-sdk', 'quad_policy'],
    python_requires='>=3.10',
    zip_safe=True,
    maintainer='quad_sim maintainers',
    description='Quadcopter digital twin: batched NumPy simulation core and ROS 2 nodes.',
    license='Apache-2.0',
    entry_points={'console_scripts': [f'{n} = quad_sim.ros.{n}:main' for n in NODES]},
)
