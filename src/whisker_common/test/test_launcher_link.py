"""A process started with child_environment() ends when its launcher is SIGKILLed (Linux)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from whisker_common.launcher_link import LAUNCHER_PID_VARIABLE, child_environment, end_with_launcher

linux_only = pytest.mark.skipif(not sys.platform.startswith('linux'), reason='PR_SET_PDEATHSIG is Linux')

CHILD = """
import os, signal, sys, time
from whisker_common.launcher_link import LAUNCHER_PID_VARIABLE, end_with_launcher
armed = end_with_launcher()
signal.signal(signal.SIGTERM, lambda *_: (open(sys.argv[1], 'w').write('SIGTERM'), sys.exit(0)))
# The variable is gone from the environment the node's own children would get.
kept = LAUNCHER_PID_VARIABLE in os.environ
print('armed' if armed and not kept else f'armed={armed} kept={kept}', flush=True)
time.sleep(120)
"""


def _wait_for(path: Path, seconds: float = 20.0) -> str:
    deadline = time.monotonic() + seconds
    while not (path.exists() and path.read_text()):
        if time.monotonic() > deadline:
            raise AssertionError(f'{path} never written')
        time.sleep(0.02)
    return path.read_text()


def test_without_the_variable_nothing_is_armed(monkeypatch):
    monkeypatch.delenv(LAUNCHER_PID_VARIABLE, raising=False)
    assert end_with_launcher() is False


def test_child_environment_names_this_process_and_keeps_the_rest():
    env = child_environment({'EXTRA': '1'})
    assert env[LAUNCHER_PID_VARIABLE] == str(os.getpid())
    assert env['EXTRA'] == '1' and env['PATH'] == os.environ['PATH']


@linux_only
def test_child_gets_sigterm_when_its_launcher_is_killed(tmp_path):
    """Armed, the variable consumed, and SIGTERM (a clean shutdown) once the launcher is SIGKILLed."""
    child_script, launcher_script = tmp_path / 'child.py', tmp_path / 'launcher.py'
    child_script.write_text(CHILD)
    terminated, child_pid_file = tmp_path / 'terminated', tmp_path / 'child.pid'
    launcher_script.write_text(
        textwrap.dedent(f"""
        import subprocess, sys, time
        from whisker_common.launcher_link import child_environment
        child = subprocess.Popen([sys.executable, {str(child_script)!r}, {str(terminated)!r}],
                                 env=child_environment(), stdout=subprocess.PIPE, text=True)
        line = child.stdout.readline().strip()
        open({str(child_pid_file)!r}, 'w').write(f'{{child.pid}} {{line}}')
        time.sleep(120)
    """)
    )
    launcher = subprocess.Popen([sys.executable, str(launcher_script)], env=dict(os.environ))
    try:
        child_pid, state = _wait_for(child_pid_file).split()
        assert state == 'armed'
        assert not terminated.exists()
        launcher.kill()  # no chance to clean up
        launcher.wait(timeout=10)
        assert _wait_for(terminated) == 'SIGTERM'
    finally:
        launcher.kill()
        if child_pid_file.exists():
            try:
                os.kill(int(child_pid_file.read_text().split()[0]), signal.SIGKILL)
            except ProcessLookupError:
                pass
