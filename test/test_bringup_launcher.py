"""The pip-based launcher starts a whole graph as processes and stops all of them."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest


def children_of(pid: int) -> list[int]:
    """PIDs whose parent is ``pid`` (from /proc)."""
    found = []
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except (FileNotFoundError, ProcessLookupError, IndexError):
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != 'Z'


def start_launcher(graph, *args: str):
    from ros_harness import package_executable

    cmd = [str(package_executable('whisker_bringup', 'launcher')), *args]
    return graph.start_command('launcher', cmd)


@pytest.mark.parametrize('how', ['sigint', 'duration'])
def test_launcher_runs_the_g1_graph_and_leaves_no_process(graph, probe, how):
    from whisker_interfaces.msg import WhiskCycle, WhiskerDeflection

    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    probe.subscribe('whisk/cycle', WhiskCycle)
    extra = ['--duration', '25'] if how == 'duration' else []
    launcher = start_launcher(graph, 'g1', '--set', 'sim.real_time_factor=1.0', *extra)
    probe.wait_for('whiskers/deflection', count=20, timeout=60, graph=graph)
    probe.wait_for('whisk/cycle', count=1, timeout=60, graph=graph)
    nodes = children_of(launcher.pid)
    assert len(nodes) == 2, f'expected sim and whisk_generator, got {nodes}\n{launcher.output()}'
    if how == 'sigint':
        launcher.send(signal.SIGINT)
    deadline = time.monotonic() + 60
    while launcher.alive() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not launcher.alive(), 'launcher did not exit'
    assert launcher.process.returncode == 0, launcher.output()
    assert [pid for pid in nodes if alive(pid)] == [], 'node processes outlived the launcher'
    out = launcher.output()
    assert '[sim]' in out and '[whisk_generator]' in out, 'node output is not prefixed by node name'
    assert 'started 2 nodes' in out and 'stopping' in out


def test_launcher_names_an_unknown_graph_and_override(graph):
    import subprocess

    from ros_harness import package_executable

    exe = str(package_executable('whisker_bringup', 'launcher'))
    bad_graph = subprocess.run([exe, 'no_such_graph'], capture_output=True, text=True, timeout=60)
    assert bad_graph.returncode == 2
    assert "no graph 'no_such_graph'" in bad_graph.stderr and 'demo' in bad_graph.stderr
    bad_set = subprocess.run([exe, 'g1', '--set', 'nosuchnode.x=1'], capture_output=True, text=True, timeout=60)
    assert bad_set.returncode == 2 and 'nosuchnode' in bad_set.stderr


def test_graphs_and_launch_files_agree():
    from whisker_bringup.graph import available_graphs, load_graph
    from whisker_common.package_files import share_dir

    share = share_dir('whisker_bringup')
    launch_files = {p.name.removesuffix('.launch.py') for p in (share / 'launch').glob('*.launch.py')}
    assert set(available_graphs()) == launch_files
    for name in available_graphs():
        graph = load_graph(name)
        assert graph.params_file.is_file()
        # Every section of the parameters file names a node of the graph (no stale sections).
        assert set(graph.parameters) <= {n.name for n in graph.nodes}, name
        assert os.path.basename(graph.params_file) == f'{name}.yaml'
