"""Where an experiment's runs execute: local processes (the default) or a Ray cluster.

:func:`whisker_bringup.experiments.runner.execute_runs` takes any ``concurrent.futures.Executor``.
This module makes the two the stack ships:

* ``local``: ``jobs`` spawned processes on this machine (:func:`runner.make_executor`);
* ``ray``: :class:`RayExecutor`, the same worker calls as Ray tasks on a cluster, started here
  (``address='local'``: a one-machine cluster for this process only) or joined
  (``'auto'``: the cluster this machine belongs to; ``'HOST:PORT'``: its head). Each task asks
  for one CPU, so the cluster runs as many at once as it has cores; a task whose worker process
  dies or whose run raises is retried up to ``max_retries`` times, then reported like any failed
  run. The workers must see the project's environment (``source env.sh`` before ``ray start``)
  and the run directories (a file system shared by every node).

A run's data depend only on its parameters (seeded), so both engines write the same bytes.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
from collections.abc import Callable
from typing import Any, ParamSpec, TypeVar

from whisker_bringup.experiments.runner import make_executor

ENGINES = ('local', 'ray')
#: Retries of a Ray task (a crashed worker process or an exception of the run) before it fails.
DEFAULT_MAX_RETRIES = 2

_P = ParamSpec('_P')
_T = TypeVar('_T')


class RayExecutor(cf.Executor):
    """``concurrent.futures`` on Ray: ``submit(fn, *args)`` runs ``fn(*args)`` as a Ray task."""

    def __init__(
        self,
        *,
        address: str = 'auto',
        max_retries: int = DEFAULT_MAX_RETRIES,
        num_cpus: float = 1.0,
        local_cpus: int | None = None,
    ) -> None:
        """``num_cpus`` per task; ``local_cpus``: the size of a ``'local'`` cluster (default: every core)."""
        try:
            import ray
        except ImportError as exc:  # pragma: no cover - ray is in requirements/tools.txt
            raise ValueError(f'the ray engine needs the ray package ({exc})') from None
        if max_retries < 0:
            raise ValueError(f'max_retries must be >= 0, got {max_retries}')
        self._ray = ray
        self._owns = not ray.is_initialized()
        if self._owns:
            options: dict[str, Any] = {'log_to_driver': False, 'configure_logging': False}
            if address == 'local':
                options.update(address='local', include_dashboard=False, num_cpus=local_cpus)
            else:
                options['address'] = address
            try:
                ray.init(**options)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise ValueError(f'cannot reach the Ray cluster at {address!r}: {exc}') from None
        # Ray types a remote function by its fixed arity; the variadic _call matches none of them.
        self._task: Any = ray.remote(num_cpus=num_cpus, max_retries=max_retries, retry_exceptions=True)(_call)

    @property
    def cluster_cpus(self) -> int:
        """CPUs of the cluster: the runs it executes at once."""
        return int(self._ray.cluster_resources().get('CPU', 0))

    def submit(self, fn: Callable[_P, _T], /, *args: _P.args, **kwargs: _P.kwargs) -> cf.Future[_T]:
        future: cf.Future[_T] = self._task.remote(fn, *args, **kwargs).future()
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()


def _call(fn: Callable[_P, _T], *args: _P.args, **kwargs: _P.kwargs) -> _T:
    """A task runs whatever it is given."""
    return fn(*args, **kwargs)


def add_engine_arguments(parser: argparse.ArgumentParser) -> None:
    """``--engine`` and ``--address``, as every command that runs shards takes them."""
    parser.add_argument(
        '--engine',
        choices=ENGINES,
        default='local',
        help='local: worker processes on this machine (--jobs); ray: Ray tasks on a cluster (--address)',
    )
    parser.add_argument(
        '--address',
        help="with --engine ray: 'auto' (this machine's cluster, the default), "
        "HOST:PORT of a head node, or 'local' (a cluster for this run only)",
    )


def make_engine(engine: str, *, jobs: int, address: str | None = None) -> cf.Executor:
    """The executor of ``engine``: local processes (``jobs`` of them) or a Ray cluster at ``address``."""
    if engine == 'local':
        if address is not None:
            raise ValueError('--address is for the ray engine')
        return make_executor(jobs)
    if engine == 'ray':
        return RayExecutor(address=address or 'auto', local_cpus=jobs if address == 'local' else None)
    raise ValueError(f'engine must be one of {ENGINES}, got {engine!r}')
