"""Find a package's data files (config/, launch/), installed share directory and executables.

:func:`share_dir` looks in the source tree next to the Python package first (a source checkout
or a ``--symlink-install`` build), then in the install prefix's ``share/<package>`` found from
the module's location, then through the ament index. :func:`installed_share` and
:func:`package_executable` ask the ament index (``ament_index_python``, the lookup ``ros2 run``
and ``ros2 pkg prefix`` use), so an overlay workspace wins over the one below it.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import yaml


def share_dir(package: str) -> Path:
    """Return the directory holding ``package.xml`` and ``config/`` of ``package``."""
    spec = importlib.util.find_spec(package)
    if spec is not None and spec.origin is not None:
        module_dir = Path(spec.origin).resolve().parent
        source_root = module_dir.parent
        if (source_root / 'package.xml').is_file():
            return source_root
        for parent in module_dir.parents:
            candidate = parent / 'share' / package
            if (candidate / 'package.xml').is_file():
                return candidate
    try:
        return installed_share(package)
    except FileNotFoundError:
        raise FileNotFoundError(f'cannot find the share directory of package {package!r}') from None


def _ament_prefix(package: str) -> str:
    """The ament prefix registering ``package``; FileNotFoundError, one line, where there is none:
    the package not built, AMENT_PREFIX_PATH unset (env.sh not sourced) or no ament index."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    except ImportError:
        raise FileNotFoundError(f'package {package}: no ament_index_python (source env.sh first)') from None
    try:
        return str(get_package_prefix(package))
    except (PackageNotFoundError, OSError, ValueError):  # OSError: AMENT_PREFIX_PATH unset; ValueError: bad name
        raise FileNotFoundError(
            f'package {package} is not in the ament index (AMENT_PREFIX_PATH): source env.sh first'
        ) from None


def installed_share(package: str) -> Path:
    """``<prefix>/share/<package>`` of the ament prefix that registers ``package``."""
    return Path(_ament_prefix(package), 'share', package)


def package_executable(package: str, name: str) -> Path:
    """``<prefix>/lib/<package>/<name>``: the executable ``ros2 run <package> <name>`` starts."""
    prefix = _ament_prefix(package)
    path = Path(prefix, 'lib', package, name)
    if not path.is_file():
        raise FileNotFoundError(f'package {package} ({prefix}) has no executable {name}')
    return path


def config_file(package: str, name: str) -> Path:
    """Return ``share/<package>/config/<name>``; raise FileNotFoundError naming it if absent."""
    path = share_dir(package) / 'config' / name
    if not path.is_file():
        raise FileNotFoundError(f'config file not found: {path}')
    return path


def load_defaults(package: str, node_key: str) -> dict[str, Any]:
    """Return the ``ros__parameters`` of ``node_key`` in ``<package>/config/defaults.yaml``.

    ROS-free, so the direct (no-ROS) simulation paths read the same defaults the nodes declare.
    """
    path = config_file(package, 'defaults.yaml')
    with path.open() as stream:
        data = yaml.safe_load(stream) or {}
    try:
        return dict(data[node_key]['ros__parameters'])
    except (KeyError, TypeError) as exc:
        raise KeyError(f'{path}: no "{node_key}: ros__parameters:" section') from exc
