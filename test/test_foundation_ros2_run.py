"""The `ros2 run` contract: every ament_python package is indexed and installs its executables.

`ros2 run <pkg> <exe>` finds `<prefix>/lib/<pkg>/<exe>` of the prefix whose ament index has
`share/ament_index/resource_index/packages/<pkg>`. This checks that for every console script
declared by every ament_python package under src/, in the built workspace.
"""

from __future__ import annotations

import ast
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / 'ros2_ws' / 'install'


def console_scripts(setup_py: Path) -> list[str]:
    """Executable names of the ``console_scripts`` entry points in a setup.py."""
    tree = ast.parse(setup_py.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    entries = ast.literal_eval(value)
                    return [entry.split('=')[0].strip() for entry in entries]
    return []


PACKAGES = sorted(p.parent for p in (ROOT / 'src').glob('*/setup.py'))
EXECUTABLES = [(pkg.name, exe) for pkg in PACKAGES for exe in console_scripts(pkg / 'setup.py')]


def test_every_python_package_declares_its_nodes():
    assert {p.name for p in PACKAGES} >= {'whisker_sim', 'whisker_bringup'}
    for pkg in PACKAGES:
        assert (pkg / 'resource' / pkg.name).is_file(), f'{pkg.name}: resource marker missing'
        assert (pkg / 'package.xml').is_file()
        assert f'$base/lib/{pkg.name}' in (pkg / 'setup.cfg').read_text()


@pytest.mark.parametrize('package', [p.name for p in PACKAGES])
def test_package_is_in_the_ament_index(package):
    marker = INSTALL / package / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
    assert marker.is_file(), f'{marker} missing: `ros2 run {package} ...` would not find the package'
    assert (INSTALL / package / 'share' / package / 'package.xml').is_file()
    prefixes = os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
    assert str(INSTALL / package) in prefixes, f'{package} prefix not on AMENT_PREFIX_PATH (env.sh)'


@pytest.mark.parametrize(('package', 'executable'), EXECUTABLES, ids=[f'{p}/{e}' for p, e in EXECUTABLES])
def test_executable_is_where_ros2_run_looks(package, executable):
    from ros_harness import package_executable

    path = INSTALL / package / 'lib' / package / executable
    assert path.is_file(), f'{path} missing'
    assert os.access(path, os.X_OK), f'{path} is not executable'
    assert package_executable(package, executable) == path
