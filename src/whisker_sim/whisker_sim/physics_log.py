"""MuJoCo's diagnostics in Python: its warning counters as :class:`PhysicsWarning` records, its
log messages on the ``whisker_sim.physics`` logger, and no ``MUJOCO_LOG.TXT``.

ROS-free; the simulator installs it when it is created, and a node can point the messages at its
own logger (:func:`set_physics_log_sink`).

Two channels carry MuJoCo's complaints:

* ``mjData.warning``: one counter per ``mujoco.mjtWarning`` (``mjWARN_BADQACC`` when the
  accelerations blow up, ``mjWARN_CONTACTFULL``, ``mjWARN_CNSTRFULL``, ...). On a bad
  acceleration MuJoCo resets the state to the model's reference configuration and goes on
  stepping: without a look at the counters after every physics call the run continues from a
  teleported state. :class:`WarningMonitor` reads them after each call (a compare on seven
  integers when nothing happened) and clears them, so each record counts one call's warnings.
* the warning message (``mju_warning``), which MuJoCo's default log handler prints to stderr and
  appends to ``MUJOCO_LOG.TXT`` in the working directory. The Python bindings (mujoco 4.0) do not
  bind ``mju_setLogHandler``; they do bind the legacy warning hook ``mju_user_warning``
  (``mujoco.set_mju_user_warning``), which the default handler calls instead of printing and
  writing the file (MuJoCo's "Default handler" documentation), and the default handler's
  configuration (``mujoco.MjLogConfig``). :func:`install_physics_log` sets both: warnings go to
  the sink, and the default handler never writes a file even if the hook is removed later.
  Errors (``mju_error``) are turned into ``mujoco.FatalError`` exceptions by the bindings' own
  thread-local handler and never reach the file either.

The hook is global to the process (MuJoCo's handlers are): it is installed once and forwards to
whatever sink is set at the time of the message.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

LOGGER_NAME = 'whisker_sim.physics'

_logger = logging.getLogger(LOGGER_NAME)
_WARNING_NAMES = tuple(mujoco.mjtWarning(i).name for i in range(int(mujoco.mjtWarning.mjNWARNING)))
_lock = threading.Lock()
_sink: Callable[[str], None] | None = None


@dataclass(frozen=True)
class PhysicsWarning:
    """MuJoCo warnings of one kind raised during one physics call of the simulator.

    ``name`` is the ``mujoco.mjtWarning`` name (e.g. ``'mjWARN_BADQACC'``), ``count`` how often
    it was raised in the call (MuJoCo's reset after a bad acceleration restarts its counter, so
    at least this often), ``time`` the simulation time [s] at the end of the call (0 for the
    settling of a reset), ``info`` MuJoCo's detail of the last one (the DOF of a bad
    acceleration, the requested size of a full buffer) and ``text`` MuJoCo's description.
    """

    name: str
    count: int
    time: float
    info: int
    text: str

    def __str__(self) -> str:
        return f'MuJoCo {self.name} x{self.count} at t = {self.time:.4f} s: {self.text}'


class WarningMonitor:
    """The warning counters of the simulator's ``mjData``: :meth:`check` after each physics call.

    Keeps the records until :meth:`take`, at most ``max_pending`` of them (the oldest are
    dropped; ``dropped`` counts them), so a caller that never looks costs bounded memory.
    :meth:`bind` moves it to a rebuilt ``mjData``; records not yet taken are kept.
    """

    def __init__(self, *, max_pending: int = 1000) -> None:
        self._counts = np.zeros(len(_WARNING_NAMES), dtype=np.int32)
        self._info = np.zeros(len(_WARNING_NAMES), dtype=np.int32)
        self._pending: list[PhysicsWarning] = []
        self._max_pending = int(max_pending)
        self.dropped = 0

    def bind(self, data: mujoco.MjData) -> None:
        """Watch ``data``'s counters from now on, starting from zero."""
        self._counts = data.warning.number  # views of mjData's counters
        self._info = data.warning.lastinfo
        self._counts[:] = 0

    def check(self, time: float) -> bool:
        """Record the warnings raised since the last check (at simulation ``time`` [s]), clear the
        counters; return whether there were any."""
        counts = self._counts
        if not counts.any():
            return False
        for index in np.flatnonzero(counts):
            info = int(self._info[index])
            self._pending.append(
                PhysicsWarning(
                    name=_WARNING_NAMES[index],
                    count=int(counts[index]),
                    time=float(time),
                    info=info,
                    text=mujoco.mju_warningText(int(index), info),
                )
            )
        counts[:] = 0
        excess = len(self._pending) - self._max_pending
        if excess > 0:
            del self._pending[:excess]
            self.dropped += excess
        return True

    def take(self) -> list[PhysicsWarning]:
        """The records since the last call, oldest first; the list starts afresh."""
        pending, self._pending = self._pending, []
        return pending


def install_physics_log() -> None:
    """Route MuJoCo's warning messages to the sink (default: the ``whisker_sim.physics`` logger)
    and stop MuJoCo's default handler from writing ``MUJOCO_LOG.TXT``. Idempotent; cheap."""
    with _lock:
        if mujoco.get_mju_user_warning() is not _forward:
            mujoco.set_mju_user_warning(_forward)
        config = mujoco.MjLogConfig.get()
        if config.logto_file:
            config.logto_file = False
            config.set()


def set_physics_log_sink(sink: Callable[[str], None] | None) -> Callable[[str], None] | None:
    """Send MuJoCo's warning messages to ``sink`` (e.g. a ROS logger's ``warning``); None: back to
    the ``whisker_sim.physics`` logger. Returns the previous sink."""
    global _sink
    with _lock:
        previous, _sink = _sink, sink
    return previous


def _forward(message: str) -> None:
    """MuJoCo's warning hook: hand the message to the sink. Never raises into MuJoCo."""
    text = message.strip()
    sink = _sink
    try:
        if sink is None:
            _logger.warning('%s', text)
        else:
            sink(text)
    except Exception:  # a broken sink must not break the stepping
        _logger.exception('physics log sink failed on MuJoCo warning: %s', text)
