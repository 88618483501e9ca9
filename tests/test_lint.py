"""The repository passes its lint config (pyproject.toml: 99 columns, single quotes, one
import per line, sorted imports, bounded complexity), and its packages' manifests agree."""

import ast
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_passes():
    run = subprocess.run([sys.executable, '-m', 'ruff', 'check', 'ros_ws/src', 'scripts',
                          'tests'], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr


PACKAGES = ('quad_sim', 'quad_policy', 'quad_train')


def test_each_packages_manifests_name_the_same_packages_of_the_project():
    # colcon reads package.xml, pip setup.py: both must resolve the same graph.
    for name in PACKAGES:
        src = ROOT / 'ros_ws' / 'src' / name
        xml = {e.text for e in ET.parse(src / 'package.xml').iter() if e.tag.endswith('depend')}
        setup = ast.parse((src / 'setup.py').read_text())
        requires = next(ast.literal_eval(k.value) for n in ast.walk(setup)
                        if isinstance(n, ast.Call) for k in n.keywords
                        if k.arg == 'install_requires')
        assert xml & set(PACKAGES) == set(requires) & set(PACKAGES), name
