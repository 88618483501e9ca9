"""ament_python package quad_sim; also installs with pip (data_files carry the ament index)."""

from setuptools import find_packages
from setuptools import setup

package_name = 'quad_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'pyyaml'],
    python_requires='>=3.10',
    zip_safe=True,
    maintainer='quad_sim maintainers',
    description='Quadcopter digital twin: batched NumPy simulation core and ROS 2 nodes.',
    license='Apache-2.0',
    entry_points={'console_scripts': []},
)
