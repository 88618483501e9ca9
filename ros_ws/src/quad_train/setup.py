"""ament_python package quad_train; also installs with pip."""

from setuptools import find_packages
from setuptools import setup

package_name = 'quad_train'

setup(
    name=package_name,
    version='0.5.0',
    packages=find_packages(exclude=['test']),
    package_data={'quad_train': ['presets/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    # The same graph as package.xml: quad_train wraps the core and flies trained policies.
    install_requires=['setuptools', 'quad_sim', 'quad_policy', 'numpy', 'gymnasium',
                      'stable-baselines3', 'matplotlib'],
    # Sharded evaluation and sweeps only (quad_train.cluster, quad_train.sweep).
    extras_require={'ray': ['ray[tune]>=2.61']},
    python_requires='>=3.10',
    zip_safe=True,
    maintainer='quad_sim maintainers',
    description='Gymnasium env, batched SB3 VecEnv, evaluation and training for quad_sim.',
    license='Apache-2.0',
    entry_points={'console_scripts': ['quad_train = quad_train.cli:main']},
)
