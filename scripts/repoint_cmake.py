"""Repoint the ROS 2 wheels' exported CMake files to this machine's Python and numpy.

The PyPI wheels of the ROS 2 Jazzy message packages were built on a manylinux image whose
Python lives in /opt/python/cp311-cp311. Their ``*Export.cmake`` files name that Python's
include directory and its numpy include directory, which do not exist here, so CMake refuses
to configure any package that links against them (every interface package does). This
rewrites those paths to the venv's Python headers and numpy headers.
"""

from __future__ import annotations

import argparse
import re
import sysconfig
from pathlib import Path

import numpy

BUILD_PYTHON = re.compile(r'/opt/python/cp311-cp311(/[^;"\s)]*)?')


def replacement(match: re.Match[str], *, python_include: str, numpy_include: str, prefix: str) -> str:
    """Map one path of the wheel build machine's Python to its local counterpart."""
    rest = match.group(1) or ''
    if 'numpy' in rest and rest.endswith('include'):
        return numpy_include
    if rest.startswith('/include/python'):
        return python_include
    if rest.startswith('/lib/python3.11/site-packages'):
        return prefix + rest
    return prefix + rest


def repoint(venv: Path) -> list[Path]:
    """Rewrite every CMake file under ``venv/share`` that names the build machine's Python."""
    python_include = sysconfig.get_paths()['include']
    numpy_include = numpy.get_include()
    changed = []
    for path in sorted((venv / 'share').glob('*/cmake/*.cmake')):
        text = path.read_text()
        if '/opt/python/cp311-cp311' not in text:
            continue
        new = BUILD_PYTHON.sub(
            lambda m: replacement(m, python_include=python_include, numpy_include=numpy_include, prefix=str(venv)),
            text,
        )
        path.write_text(new)
        changed.append(path)
    return changed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('venv', type=Path, help='the virtual environment (the ROS prefix)')
    args = parser.parse_args()
    changed = repoint(args.venv.resolve())
    print(f'[bootstrap] repointed {len(changed)} CMake export files to this Python and numpy')


if __name__ == '__main__':
    main()
