"""A started node ends with the process that started it, also when that process is killed outright.

A launcher (the stack's own graph launcher, the test harness, a benchmark) names itself in the
environment of each node it starts (:func:`child_environment`). The node's ``main`` calls
:func:`end_with_launcher` first: on Linux the kernel then sends it SIGTERM when the launcher
dies, which rclpy turns into an ordinary shutdown (a recorder still closes its bag). Without
this a SIGKILLed launcher leaves its nodes running, each stepping physics at a full core.

The variable is removed from the node's environment, so a process the node starts itself is
not tied to the node's launcher. A node started any other way (``ros2 run``, a ROS launch file)
does not see the variable and is unaffected. ROS-free.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from collections.abc import Mapping

LAUNCHER_PID_VARIABLE = 'WHISKER_LAUNCHER_PID'

_PR_SET_PDEATHSIG = 1


def child_environment(extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """This process's environment, plus ``extra``, for a node that is to end with this process.

    The kernel signals the child when the *thread* that started it ends, so start nodes from a
    thread that lives as long as they should (the main thread).
    """
    return {**os.environ, **(extra or {}), LAUNCHER_PID_VARIABLE: str(os.getpid())}


def end_with_launcher() -> bool:
    """Ask for SIGTERM when the launcher named in the environment dies; True if armed.

    Does nothing (False) without the variable or off Linux. If the launcher has already gone
    (the parent is no longer the named process), the SIGTERM is sent at once.
    """
    value = os.environ.pop(LAUNCHER_PID_VARIABLE, None)
    if value is None or not sys.platform.startswith('linux'):
        return False
    try:
        launcher_pid = int(value)
    except ValueError:
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
        return False
    if os.getppid() != launcher_pid:  # it died before the request was in place
        os.kill(os.getpid(), signal.SIGTERM)
    return True
