"""The test harness stops every process it started, also when a test fails or times out."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie still answers kill(0): look at its state.
    try:
        state = Path(f'/proc/{pid}/stat').read_text().split()[2]
    except FileNotFoundError:
        return False
    return state != 'Z'


def gone_within(pid: int, seconds: float = 5.0) -> bool:
    """True once ``pid`` is dead or a zombie; a SIGKILL takes effect asynchronously, so poll."""
    from ros_harness import wait_until

    return wait_until(lambda: not alive(pid), timeout=seconds)


def run_inner_pytest(tmp_path: Path, body: str, *extra: str) -> tuple[subprocess.CompletedProcess, list[int]]:
    """Run a throw-away test file in a separate pytest and return its result and started pids."""
    pid_file = tmp_path / 'pids.txt'
    test_file = tmp_path / 'test_inner.py'
    test_file.write_text(textwrap.dedent(body).replace('PID_FILE', repr(str(pid_file))))
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'pytest',
            str(test_file),
            '-q',
            '-p',
            'no:cacheprovider',
            f'--rootdir={ROOT}',
            '-c',
            str(ROOT / 'pytest.ini'),
            '-p',
            'conftest',
            *extra,
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=240,
        env={**os.environ, 'PYTHONPATH': os.pathsep.join([str(ROOT), os.environ.get('PYTHONPATH', '')])},
    )
    pids = [int(x) for x in pid_file.read_text().split()] if pid_file.exists() else []
    return result, pids


PUBLISHER = str(ROOT / 'test' / 'helpers' / 'publish_deflection.py')


def test_processes_stopped_when_test_fails(tmp_path):
    result, pids = run_inner_pytest(
        tmp_path,
        f"""
        import sys

        def test_fails(graph):
            node = graph.start_command('publisher', [sys.executable, {PUBLISHER!r}])
            open(PID_FILE, 'w').write(str(node.pid))
            assert node.alive()
            assert False, 'deliberate failure'
    """,
    )
    assert result.returncode == 1, result.stdout + result.stderr
    assert 'deliberate failure' in result.stdout
    assert len(pids) == 1
    assert gone_within(pids[0]), f'orphan {pids[0]} left after a failing test'


def test_processes_stopped_when_test_times_out(tmp_path):
    result, pids = run_inner_pytest(
        tmp_path,
        f"""
        import sys, time

        def test_hangs(graph):
            node = graph.start_command('publisher', [sys.executable, {PUBLISHER!r}])
            open(PID_FILE, 'w').write(str(node.pid))
            time.sleep(120)
    """,
        '--timeout=8',
    )
    assert result.returncode != 0
    assert 'Timeout' in result.stdout + result.stderr
    assert len(pids) == 1
    assert gone_within(pids[0]), f'orphan {pids[0]} left after a timed-out test'


def test_graph_context_stops_nodes_and_their_children(tmp_path):
    from ros_harness import Graph

    script = tmp_path / 'parent.py'
    child_pid_file = tmp_path / 'child.pid'
    script.write_text(
        textwrap.dedent(f"""
        import subprocess, sys, time
        child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])
        open({str(child_pid_file)!r}, 'w').write(str(child.pid))
        time.sleep(600)
    """)
    )
    try:
        with Graph(log_dir=tmp_path) as g:
            node = g.start_command('parent', [sys.executable, str(script)])
            for _ in range(200):
                if child_pid_file.exists() and child_pid_file.read_text():
                    break
                import time

                time.sleep(0.05)
            raise RuntimeError('test body failed')
    except RuntimeError:
        pass
    child = int(child_pid_file.read_text())
    assert gone_within(node.pid)
    assert gone_within(child), "a node's child process survived the graph"


def test_wait_for_reports_the_topic_and_count_on_timeout(probe):
    import pytest
    from std_msgs.msg import String

    probe.subscribe('nobody_publishes_here', String)
    with pytest.raises(TimeoutError, match='nobody_publishes_here: 0 messages'):
        probe.wait_for('nobody_publishes_here', count=1, timeout=0.5)


def test_probe_takes_a_1khz_stream_with_little_cpu(graph, probe):
    """The probe keeps up with the sim's stream (100 messages per second) on a fraction of a
    core, so the processes under test keep the machine's cores."""

    from whisker_interfaces.msg import WhiskerDeflection

    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    graph.start('whisker_sim', 'sim', params={'marker_rate': 0.0})
    probe.wait_for('whiskers/deflection', count=50, timeout=90, graph=graph)
    n0, c0, w0 = len(probe.messages('whiskers/deflection')), time.process_time(), time.monotonic()
    time.sleep(4.0)
    used = (time.process_time() - c0) / (time.monotonic() - w0)
    rate = (len(probe.messages('whiskers/deflection')) - n0) / 4.0
    assert rate > 50, f'{rate:.0f} deflection messages per second'
    assert used < 0.4, f'the test process used {used:.0%} of a core taking {rate:.0f} messages/s'


def test_node_ends_when_the_test_process_is_killed_outright(tmp_path):
    """SIGKILL runs no teardown: the sim node still ends, told by the kernel (launcher_link)."""
    result, pids = run_inner_pytest(
        tmp_path,
        """
        import os, signal

        def test_killed(graph, probe):
            from whisker_interfaces.msg import WhiskerDeflection
            probe.subscribe('whiskers/deflection', WhiskerDeflection)
            node = graph.start('whisker_sim', 'sim', params={'real_time_factor': 1.0})
            probe.wait_for('whiskers/deflection', count=5, timeout=90, graph=graph)
            open(PID_FILE, 'w').write(str(node.pid))
            os.kill(os.getpid(), signal.SIGKILL)
    """,
    )
    assert result.returncode == -signal.SIGKILL, result.stdout + result.stderr
    assert len(pids) == 1
    assert gone_within(pids[0], 20.0), f'sim node {pids[0]} outlived the killed test process'
