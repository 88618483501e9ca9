"""ament_python package quad_policy; also installs with pip."""

import os
from pathlib import Path

from setuptools import find_packages
from setuptools import setup

package_name = 'quad_policy'
FLIGHT_FILES = ('model.zip', 'model_vecnormalize.pkl', 'sim.yaml', 'config.yaml', 'README.md')
"""What a shipped policy needs to fly, and its card."""


def shipped_policies() -> list[tuple[str, list[str]]]:
    """The shipped policies (the repository's ``policies/``, the nearest above this package:
    ../../../policies in a checkout, ../../policies in the Docker image's workspace), installed
    under share/quad_policy/policies so that a policy's name finds it from any directory."""
    here = Path(__file__).resolve().parent
    found = next((d / 'policies' for d in here.parents
                  if (d / 'policies' / 'default' / 'model.zip').is_file()), None)
    if found is None:
        return []
    # data_files sources are relative to this directory (setuptools' rule).
    return [(f'share/{package_name}/policies/{folder.name}',
             [os.path.relpath(f, here) for f in (folder / n for n in FLIGHT_FILES)
              if f.is_file()])
            for folder in sorted(found.iterdir()) if (folder / 'model.zip').is_file()]


setup(
    name=package_name,
    version='0.5.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        *shipped_policies(),
    ],
    install_requires=['setuptools', 'numpy', 'torch', 'gymnasium', 'stable-baselines3'],
    python_requires='>=3.10',
    zip_safe=True,
    maintainer='quad_sim maintainers',
    description='Fly a trained SB3 policy of quad_sim: find, load, normalise, infer.',
    license='Apache-2.0',
)
