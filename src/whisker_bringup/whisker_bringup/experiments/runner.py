"""Run many independent simulation runs: resumable, with progress, on any executor.

An experiment is a list of :class:`RunSpec` (a name and the parameters of one run: one sweep,
one batch of trials) and a *worker*, a module-level function
``worker(spec, run_dir, context) -> dict`` that creates the directory ``run_dir`` (it does not
exist when the worker starts; its parent does), writes the run's data (a bag, shards) there
and returns a few statistics. :func:`execute_runs` gives every run
its directory ``<root>/<spec.name>/`` and:

* **resumes**: a run is *finished* when its directory holds the done marker ``done.json``
  (written by the parent after the worker returned, so it exists only for complete data);
  finished runs are skipped. A directory without the marker is what an interrupted or failed
  run left behind: it is deleted and the run is redone. A finished run whose recorded
  parameters differ from the spec raises :class:`RunConflictError` rather than mixing data of
  two configurations;
* **spreads over cores**: with ``jobs > 1`` the runs go to a ``ProcessPoolExecutor`` (``spawn``
  start method, so MuJoCo never inherits a forked parent's state). Any other
  ``concurrent.futures.Executor`` can be passed instead, e.g. a dask.distributed cluster's
  ``Client.get_executor()``; the worker and its arguments are then pickled to the remote
  processes, and ``root`` must be on a file system they share with this process;
* **shows progress** with tqdm (disabled automatically when stderr is not a terminal);
* **retries** (``retries`` > 0): a run that raises is started again, from an empty directory,
  up to ``retries`` more times before it counts as failed (a transient failure, e.g. a worker
  process that died, then costs one more attempt instead of a later call);
* **fails late**: a run that raises (on its last attempt) does not stop the others;
  :class:`RunFailedError` lists every failure at the end, and the failed runs are redone on the
  next call.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing
import os
import shutil
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ParamSpec, TypeVar

from tqdm import tqdm

DONE_MARKER = 'done.json'

Worker = Callable[['RunSpec', str, Any], dict]

_P = ParamSpec('_P')
_T = TypeVar('_T')


class RunConflictError(RuntimeError):
    """A finished run on disk was made with other parameters than the one asked for now."""


class RunFailedError(RuntimeError):
    """One or more runs raised; ``failures`` maps run name to the formatted traceback."""

    def __init__(self, failures: Mapping[str, str]) -> None:
        self.failures = dict(failures)
        names = ', '.join(sorted(self.failures))
        first = next(iter(self.failures.values()))
        super().__init__(f'{len(self.failures)} run(s) failed ({names}); first failure:\n{first}')

    @property
    def reasons(self) -> dict[str, str]:
        """Run name -> the one line that says why it failed (the traceback's last line)."""
        out = {}
        for name, text in self.failures.items():
            lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
            out[name] = lines[-1] if lines else 'unknown failure'
        return out


@dataclass(frozen=True)
class RunSpec:
    """One run: ``name`` (its directory name, unique in the experiment) and its parameters.

    ``params`` must be JSON-serialisable; they are recorded in the done marker and compared on
    resume.
    """

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.name or '/' in self.name or self.name in ('.', '..'):
            raise ValueError(f'run name {self.name!r} must be a non-empty directory name without "/"')


@dataclass
class ExecutionSummary:
    """What :func:`execute_runs` did: runs executed now, runs found finished, every run's record."""

    executed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    discarded: list[str] = field(default_factory=list)
    records: dict[str, dict] = field(default_factory=dict)

    @property
    def worker_seconds(self) -> float:
        """Sum of the wall time the workers spent on the runs executed now."""
        return float(sum(self.records[n]['wall_s'] for n in self.executed))


def _jsonable(params: Mapping[str, Any]) -> Any:
    return json.loads(json.dumps(params, sort_keys=True))


def read_marker(run_dir: str | os.PathLike[str]) -> dict | None:
    """The done marker of ``run_dir`` (None if the run is not finished)."""
    path = Path(run_dir) / DONE_MARKER
    if not path.is_file():
        return None
    try:
        marker: dict = json.loads(path.read_text())
        return marker
    except (OSError, json.JSONDecodeError):
        return None  # a marker torn by a crash counts as unfinished


def write_marker(run_dir: str | os.PathLike[str], record: Mapping[str, Any]) -> Path:
    """Write the done marker atomically (temporary file, then rename)."""
    path = Path(run_dir) / DONE_MARKER
    tmp = path.with_name(DONE_MARKER + '.tmp')
    tmp.write_text(json.dumps(record, indent=1, sort_keys=True))
    os.replace(tmp, path)
    return path


def _call_worker(worker: Worker, spec: RunSpec, run_dir: str, context: Any) -> tuple[dict, float]:
    """Runs in the worker process: the run and its wall time."""
    t0 = time.perf_counter()
    stats = worker(spec, run_dir, context)
    return dict(stats or {}), time.perf_counter() - t0


class InlineExecutor(cf.Executor):
    """Runs each submitted call at once in this process (``jobs=1``): same code path, no processes."""

    def submit(self, fn: Callable[_P, _T], /, *args: _P.args, **kwargs: _P.kwargs) -> cf.Future[_T]:
        future: cf.Future[_T] = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future like a pool does
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            future.set_exception(exc)
        return future


def default_jobs() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _log_progress(desc: str, *, executed: int, todo: int, finished: int, total: int, elapsed_s: float) -> None:
    """One progress line: runs finished of all, this call's share and time, the time it still needs."""
    left_s = elapsed_s / executed * (todo - executed)
    print(
        f'{desc}: {finished}/{total} runs done ({executed} now, {elapsed_s / 60:.1f} min), '
        f'about {left_s / 60:.1f} min left',
        file=sys.stderr,
        flush=True,
    )


def make_executor(jobs: int) -> cf.Executor:
    """``InlineExecutor`` for one job, else a spawn-context ``ProcessPoolExecutor`` of ``jobs`` workers."""
    if jobs < 1:
        raise ValueError(f'jobs must be >= 1, got {jobs}')
    if jobs == 1:
        return InlineExecutor()
    return cf.ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context('spawn'))


def plan_state(runs: Sequence[RunSpec], root: str | os.PathLike[str]) -> tuple[list[RunSpec], list[str]]:
    """Split ``runs`` into those to do and the names of those finished; check finished params."""
    root = Path(root)
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f'duplicate run names: {dup}')
    todo, done = [], []
    for spec in runs:
        marker = read_marker(root / spec.name)
        if marker is None:
            todo.append(spec)
            continue
        if marker.get('params') != _jsonable(spec.params):
            raise RunConflictError(
                f'{root / spec.name} is a finished run made with other parameters '
                f'({marker.get("params")!r}, now {_jsonable(spec.params)!r}); use another output directory '
                f'or delete that run to redo it'
            )
        done.append(spec.name)
    return todo, done


def _clear_run(run_dir: Path) -> bool:
    """Delete what a partial or failed attempt left in ``run_dir``; True if there was anything."""
    if run_dir.exists() or run_dir.is_symlink():
        shutil.rmtree(run_dir)
        return True
    return False


def _finish_run(run_dir: Path, spec: RunSpec, stats: Any, wall: float, attempts: int | None) -> dict[str, Any]:
    """Mark ``spec``'s run finished (its marker file) and return the marker's record."""
    record = {
        'run': spec.name,
        'params': _jsonable(spec.params),
        'stats': stats,
        'wall_s': wall,
        'finished': time.strftime('%Y-%m-%dT%H:%M:%S%z'),
    }
    if attempts is not None:
        record['attempts'] = attempts
    run_dir.mkdir(exist_ok=True)
    write_marker(run_dir, record)
    return record


class _Progress:
    """The progress of one :func:`execute_runs`: a bar with ETA on a terminal; elsewhere (a log
    file, CI) a plain line every tenth of the runs."""

    def __init__(self, *, desc: str, total: int, done: int, todo: int, progress: bool | None) -> None:
        self.desc, self.total, self.done, self.todo = desc, total, done, todo
        self.bar = tqdm(
            total=total,
            initial=done,
            desc=desc,
            unit='run',
            disable=(None if progress is None else not progress),
            dynamic_ncols=True,
        )
        self.log_lines = progress is None and self.bar.disable and bool(todo)
        self.log_every = max(1, todo // 10)
        self.started = time.monotonic()

    def write(self, line: str) -> None:
        self.bar.write(line)

    def executed(self, count: int) -> None:
        """The ``count``-th run of this call finished."""
        self.bar.update(1)
        if self.log_lines and (count % self.log_every == 0 or count == self.todo):
            _log_progress(
                self.desc,
                executed=count,
                todo=self.todo,
                finished=self.done + count,
                total=self.total,
                elapsed_s=time.monotonic() - self.started,
            )

    def close(self) -> None:
        self.bar.close()


def execute_runs(
    runs: Iterable[RunSpec],
    worker: Worker,
    *,
    root: str | os.PathLike[str],
    context: Any = None,
    jobs: int = 1,
    executor: cf.Executor | None = None,
    progress: bool | None = None,
    desc: str = 'runs',
    max_runs: int | None = None,
    retries: int = 0,
) -> ExecutionSummary:
    """Execute the unfinished runs of ``runs`` with ``worker``; see the module docstring.

    ``executor`` (any ``concurrent.futures.Executor``) overrides ``jobs``; it is not shut down
    here. ``progress`` None shows the bar only on a terminal. ``max_runs`` stops after that
    many runs were executed (the rest stay unfinished for a later call), e.g. to split the
    work into sessions. ``retries``: how many more times a run that raised is started again
    (its directory emptied first) before it is reported as failed; 0: never.
    """
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f'retries must be an integer >= 0, got {retries!r}')
    runs = list(runs)
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    todo, done = plan_state(runs, root)
    summary = ExecutionSummary(skipped=list(done))
    for name in done:
        marker = read_marker(root / name)
        assert marker is not None  # plan_state found it finished
        summary.records[name] = marker
    if max_runs is not None:
        todo = todo[: max(0, int(max_runs))]
    summary.discarded.extend(spec.name for spec in todo if _clear_run(root / spec.name))
    own = executor is None
    pool = make_executor(jobs) if executor is None else executor
    # Runs in flight: enough to keep every worker busy; one at a time inline.
    # (an executor passed in, e.g. a cluster's, gets every run at once and does its own queueing).
    if isinstance(pool, InlineExecutor):
        window = 1
    else:
        window = 2 * jobs if own else max(1, len(todo))
    failures: dict[str, str] = {}
    attempts: dict[str, int] = {}
    shown = _Progress(desc=desc, total=len(runs), done=len(done), todo=len(todo), progress=progress)
    pending: dict[cf.Future, RunSpec] = {}
    queue = list(todo)
    try:
        while queue or pending:
            while queue and len(pending) < window:
                spec = queue.pop(0)
                pending[pool.submit(_call_worker, worker, spec, str(root / spec.name), context)] = spec
            completed, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for future in [f for f in pending if f in completed]:  # in submission order
                spec = pending.pop(future)
                try:
                    stats, wall = future.result()
                except Exception as exc:  # noqa: BLE001 - reported together at the end
                    attempts[spec.name] = attempts.get(spec.name, 1) + 1
                    if attempts[spec.name] <= retries + 1:
                        shown.write(
                            f'run {spec.name} failed: {exc!r}; '
                            f'retrying (attempt {attempts[spec.name]} of {retries + 1})'
                        )
                        _clear_run(root / spec.name)
                        queue.append(spec)
                        continue
                    failures[spec.name] = ''.join(traceback.format_exception(exc))
                    tries = f' ({retries + 1} attempts)' if retries else ''
                    shown.write(f'run {spec.name} failed{tries}: {exc!r}')
                    continue
                record = _finish_run(root / spec.name, spec, stats, wall, attempts.get(spec.name))
                summary.executed.append(spec.name)
                summary.records[spec.name] = record
                shown.executed(len(summary.executed))
    except BaseException:
        for future in pending:
            future.cancel()
        if own:
            pool.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        shown.close()
    if own:
        pool.shutdown(wait=True)
    if failures:
        raise RunFailedError(failures)
    return summary
