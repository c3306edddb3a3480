"""Resumable run execution (whisker_bringup.experiments.runner): counts of runs executed, redone, skipped."""

from __future__ import annotations

import concurrent.futures as cf
import json
from pathlib import Path

import pytest

from whisker_bringup.experiments.runner import (
    DONE_MARKER,
    RunConflictError,
    RunFailedError,
    RunSpec,
    execute_runs,
    read_marker,
)


class Recorder:
    """A worker that writes one file per run and logs every run it executes (in this process)."""

    def __init__(self, *, interrupt_at: str | None = None, fail: set[str] = frozenset()) -> None:
        self.calls: list[str] = []
        self.interrupt_at = interrupt_at
        self.fail = set(fail)

    def __call__(self, spec: RunSpec, run_dir: str, context: object) -> dict:
        self.calls.append(spec.name)
        out = Path(run_dir)
        out.mkdir()
        (out / 'data.txt').write_text(f'{spec.params["value"]} {context}')
        if spec.name == self.interrupt_at:
            raise KeyboardInterrupt  # Ctrl-C in the middle of this run: its data is partial
        if spec.name in self.fail:
            raise ValueError(f'bad run {spec.name}')
        return {'value': spec.params['value'] * 2}


def specs(n: int) -> list[RunSpec]:
    return [RunSpec(f'run_{i}', {'value': i}) for i in range(n)]


def test_runs_execute_once_and_record_markers(tmp_path: Path) -> None:
    worker = Recorder()
    summary = execute_runs(specs(4), worker, root=tmp_path, context='ctx', progress=False)
    assert summary.executed == ['run_0', 'run_1', 'run_2', 'run_3']
    assert worker.calls == summary.executed
    marker = read_marker(tmp_path / 'run_2')
    assert marker['params'] == {'value': 2} and marker['stats'] == {'value': 4}
    assert (tmp_path / 'run_2' / 'data.txt').read_text() == '2 ctx'
    again = execute_runs(specs(4), worker, root=tmp_path, context='ctx', progress=False)
    assert again.executed == [] and again.skipped == ['run_0', 'run_1', 'run_2', 'run_3']
    assert len(worker.calls) == 4  # nothing redone
    assert again.records['run_3']['stats'] == {'value': 6}


def test_interrupted_run_is_discarded_and_redone_finished_ones_are_not(tmp_path: Path) -> None:
    first = Recorder(interrupt_at='run_2')
    with pytest.raises(KeyboardInterrupt):
        execute_runs(specs(5), first, root=tmp_path, progress=False)
    assert first.calls == ['run_0', 'run_1', 'run_2']
    assert (tmp_path / 'run_2' / 'data.txt').exists() and not (tmp_path / 'run_2' / DONE_MARKER).exists()
    second = Recorder()
    summary = execute_runs(specs(5), second, root=tmp_path, progress=False)
    assert second.calls == ['run_2', 'run_3', 'run_4']  # exactly the unfinished runs
    assert summary.skipped == ['run_0', 'run_1'] and summary.discarded == ['run_2']
    assert all(read_marker(tmp_path / f'run_{i}') for i in range(5))


def test_partial_output_is_deleted_before_the_redo(tmp_path: Path) -> None:
    stale = tmp_path / 'run_1'
    stale.mkdir(parents=True)
    (stale / 'half_written.mcap').write_bytes(b'\x89MCAP0\r\n')
    (stale / (DONE_MARKER + '.tmp')).write_text('{')
    summary = execute_runs(specs(2), Recorder(), root=tmp_path, progress=False)
    assert summary.discarded == ['run_1']
    assert sorted(p.name for p in stale.iterdir()) == ['data.txt', DONE_MARKER]


def test_torn_marker_counts_as_unfinished(tmp_path: Path) -> None:
    execute_runs(specs(2), Recorder(), root=tmp_path, progress=False)
    (tmp_path / 'run_0' / DONE_MARKER).write_text('{"run": "run_0", "par')  # cut by a crash
    worker = Recorder()
    execute_runs(specs(2), worker, root=tmp_path, progress=False)
    assert worker.calls == ['run_0']


def test_failures_are_collected_and_only_they_are_redone(tmp_path: Path) -> None:
    with pytest.raises(RunFailedError) as info:
        execute_runs(specs(4), Recorder(fail={'run_1', 'run_3'}), root=tmp_path, progress=False)
    assert sorted(info.value.failures) == ['run_1', 'run_3']
    assert 'bad run run_1' in info.value.failures['run_1']
    worker = Recorder()
    summary = execute_runs(specs(4), worker, root=tmp_path, progress=False)
    assert worker.calls == ['run_1', 'run_3'] and summary.skipped == ['run_0', 'run_2']


class FailsFirst(Recorder):
    """Fails the first attempt of every run in ``flaky`` (leaving a half-written directory), then succeeds."""

    def __init__(self, flaky: set[str]) -> None:
        super().__init__()
        self.flaky = set(flaky)

    def __call__(self, spec: RunSpec, run_dir: str, context: object) -> dict:
        if spec.name in self.flaky and spec.name not in self.calls:
            self.calls.append(spec.name)
            Path(run_dir).mkdir()
            raise ValueError(f'transient failure of {spec.name}')
        return super().__call__(spec, run_dir, context)


def test_retries_redo_a_failed_run_from_an_empty_directory(tmp_path: Path) -> None:
    worker = FailsFirst({'run_1'})
    summary = execute_runs(specs(3), worker, root=tmp_path, progress=False, retries=1)
    assert sorted(summary.executed) == ['run_0', 'run_1', 'run_2']
    assert worker.calls.count('run_1') == 2 and worker.calls.count('run_0') == 1
    assert read_marker(tmp_path / 'run_1')['attempts'] == 2 and 'attempts' not in read_marker(tmp_path / 'run_0')
    with pytest.raises(RunFailedError) as info:  # no retries: the same failure is reported
        execute_runs(specs(1), FailsFirst({'run_0'}), root=tmp_path / 'none', progress=False)
    assert info.value.reasons == {'run_0': 'ValueError: transient failure of run_0'}
    with pytest.raises(ValueError, match='retries'):
        execute_runs(specs(1), worker, root=tmp_path / 'bad', retries=-1)


def test_changed_parameters_of_a_finished_run_are_refused(tmp_path: Path) -> None:
    execute_runs(specs(2), Recorder(), root=tmp_path, progress=False)
    changed = [RunSpec('run_0', {'value': 10}), RunSpec('run_1', {'value': 1})]
    with pytest.raises(RunConflictError, match='run_0.*other parameters'):
        execute_runs(changed, Recorder(), root=tmp_path, progress=False)


def test_max_runs_stops_early_and_the_rest_follows(tmp_path: Path) -> None:
    worker = Recorder()
    summary = execute_runs(specs(5), worker, root=tmp_path, progress=False, max_runs=2)
    assert summary.executed == ['run_0', 'run_1'] and len(summary.records) == 2
    summary = execute_runs(specs(5), worker, root=tmp_path, progress=False)
    assert summary.executed == ['run_2', 'run_3', 'run_4']
    assert worker.calls == ['run_0', 'run_1', 'run_2', 'run_3', 'run_4']


def test_any_executor_can_be_plugged_in_and_is_left_open(tmp_path: Path) -> None:
    worker = Recorder()
    with cf.ThreadPoolExecutor(max_workers=3) as pool:
        summary = execute_runs(specs(6), worker, root=tmp_path, executor=pool, progress=False)
        assert sorted(summary.executed) == [f'run_{i}' for i in range(6)]
        assert pool.submit(lambda: 41 + 1).result() == 42  # not shut down by the runner
    assert sorted(worker.calls) == sorted(summary.executed)
    assert json.loads((tmp_path / 'run_5' / DONE_MARKER).read_text())['stats'] == {'value': 10}


def test_bad_run_names_and_duplicates_are_rejected(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match='directory name'):
        RunSpec('a/b')
    with pytest.raises(ValueError, match='duplicate run names'):
        execute_runs([RunSpec('x'), RunSpec('x')], Recorder(), root=tmp_path, progress=False)


def test_progress_lines_when_not_on_a_terminal(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # pytest's captured stderr is not a terminal: the bar is off, a line per tenth of the runs shows progress.
    execute_runs(specs(3), Recorder(), root=tmp_path, context='ctx', max_runs=2)
    execute_runs(specs(25), Recorder(), root=tmp_path, context='ctx', desc='shards')
    lines = capsys.readouterr().err.splitlines()
    assert lines[:2] == [line for line in lines if line.startswith('runs: ')]
    assert lines[1].startswith('runs: 2/3 runs done (2 now,')
    shards = [line for line in lines if line.startswith('shards: ')]
    assert len(shards) == 12 and shards[0].startswith('shards: 4/25 runs done (2 now,')
    assert shards[-1].startswith('shards: 25/25 runs done (23 now,') and 'about 0.0 min left' in shards[-1]
    execute_runs(specs(3), Recorder(), root=tmp_path / 'quiet', context='ctx', progress=False)
    assert capsys.readouterr().err == ''
