"""scripts/bootstrap.sh: clear one-sentence failures, no trusted half-made venv, idempotent rerun."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASE_PYTHON = getattr(sys, '_base_executable', sys.executable)
TOOLS = [
    'bash',
    'dirname',
    'flock',
    'sha256sum',
    'cat',
    'cut',
    'awk',
    'rm',
    'sort',
    'xargs',
    'find',
    'mkdir',
    'touch',
    'printf',
    'grep',
    'sed',
    'env',
    'df',
]


def scratch_checkout(tmp_path: Path) -> Path:
    """A copy of the bootstrap script and requirements in a fresh directory (no venv, no build)."""
    root = tmp_path / 'checkout'
    shutil.copytree(ROOT / 'scripts', root / 'scripts')
    shutil.copytree(ROOT / 'requirements', root / 'requirements')
    (root / 'src').mkdir()
    (root / 'ros2_ws').mkdir()
    return root


def tool_dir(tmp_path: Path, *, without: tuple[str, ...] = (), fakes: dict[str, str] | None = None) -> Path:
    """A PATH directory holding the basic tools (minus ``without``) and fake scripts."""
    bin_dir = tmp_path / 'bin'
    bin_dir.mkdir()
    for tool in TOOLS + ['cc', 'gcc', 'c++', 'g++', 'make']:
        found = shutil.which(tool)
        if found and tool not in without:
            (bin_dir / tool).symlink_to(found)
    (bin_dir / 'python3.11').symlink_to(BASE_PYTHON)
    for name, body in (fakes or {}).items():
        path = bin_dir / name
        path.unlink(missing_ok=True)
        path.write_text('#!/bin/sh\n' + body + '\n')
        path.chmod(path.stat().st_mode | stat.S_IEXEC)
    return bin_dir


def run_bootstrap(root: Path, bin_dir: Path, **env: str) -> subprocess.CompletedProcess:
    clean = {k: v for k, v in os.environ.items() if k not in ('VIRTUAL_ENV', 'WHISKER_PYTHON')}
    clean.update(PATH=str(bin_dir), **env)
    return subprocess.run(
        ['bash', str(root / 'scripts' / 'bootstrap.sh')],
        cwd=root,
        env=clean,
        capture_output=True,
        text=True,
        timeout=300,
    )


def one_error_sentence(result: subprocess.CompletedProcess) -> str:
    errors = [line for line in result.stderr.splitlines() if line.startswith('[bootstrap] ERROR')]
    assert result.returncode == 1, result.stderr
    assert len(errors) == 1, result.stderr
    return errors[0]


def test_wrong_python_version_is_named(tmp_path):
    root = scratch_checkout(tmp_path)
    fake = tmp_path / 'python3.10'
    fake.write_text('#!/bin/sh\necho 3.10\n')
    fake.chmod(0o755)
    line = one_error_sentence(run_bootstrap(root, tool_dir(tmp_path), WHISKER_PYTHON=str(fake)))
    assert 'Python 3.11 is required' in line and 'Python 3.10' in line
    assert not (root / '.venv').exists()


def test_missing_compiler_is_named(tmp_path):
    root = scratch_checkout(tmp_path)
    bin_dir = tool_dir(tmp_path, without=('cc', 'gcc'))
    line = one_error_sentence(run_bootstrap(root, bin_dir))
    assert 'No C compiler found' in line and 'gcc' in line
    assert not (root / '.venv').exists()


def test_full_disk_is_named(tmp_path):
    root = scratch_checkout(tmp_path)
    df_line = 'echo "Filesystem 1024-blocks Used Available Capacity Mounted"; echo "/dev/x 100 99 1024 99% /work"'
    bin_dir = tool_dir(tmp_path, fakes={'df': df_line})
    line = one_error_sentence(run_bootstrap(root, bin_dir))
    assert 'MiB free' in line and '3 GiB' in line
    assert not (root / '.venv').exists()


def test_failed_install_leaves_no_trusted_venv(tmp_path):
    root = scratch_checkout(tmp_path)
    (root / 'requirements' / 'ros-wheels.txt').write_text('this-package-does-not-exist-whisker==0.0.1\n')
    result = run_bootstrap(root, tool_dir(tmp_path))
    line = one_error_sentence(result)
    assert 'ros-wheels.txt' in line
    assert not (root / '.venv' / '.bootstrap-complete').exists(), 'an incomplete venv was stamped complete'


def test_rerun_with_nothing_changed_rebuilds_nothing():
    stamp = ROOT / 'ros2_ws' / 'install' / '.bootstrap-src-hash'
    venv_stamp = ROOT / '.venv' / '.bootstrap-complete'
    before = (stamp.stat().st_mtime_ns, venv_stamp.stat().st_mtime_ns)
    result = subprocess.run(
        ['bash', str(ROOT / 'scripts' / 'bootstrap.sh')], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert 'building the workspace' not in result.stderr
    assert 'creating the virtual environment' not in result.stderr
    assert (stamp.stat().st_mtime_ns, venv_stamp.stat().st_mtime_ns) == before
