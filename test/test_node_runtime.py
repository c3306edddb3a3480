"""Every node under the one runtime: bad parameters, signals, a dead parent (real node processes).

* Bad start parameters: exit code 2 and one line naming the parameter, the value and what is
  allowed, no traceback, for every node package.
* Parameters set at run time (what ``ros2 param set`` sends): values against the rules are
  rejected with the reason, read-only parameters say so, integers are taken for floats, and the
  node keeps running.
* A terminal's Ctrl-C (SIGINT to the process group, then the second SIGINT ``ros2 launch``
  sends): a clean exit 0 without tracebacks, the recorder's bag complete with its metadata.
* A parent that dies (SIGKILL or SIGTERM, a parent that is not the project's launcher, as
  ``ros2 run`` or ``ros2 launch`` would be): the node ends too.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter
from ros_harness import diagnostics_report, wait_until

from whisker_common.package_files import package_executable

BAD_START_PARAMETERS = [
    ('whisker_sim', 'sim', {'timestep': math.nan}, "parameter 'timestep' = nan is not allowed"),
    ('whisker_sim', 'sim', {'seed': -1}, "parameter 'seed' = -1 is not allowed: must be an integer in [0, 4294967295]"),
    ('whisker_sim', 'sim', {'segments': 1000}, "parameter 'segments' = 1000 is not allowed"),
    ('whisker_sim', 'sim', {'real_time_factor': math.nan}, "parameter 'real_time_factor' = nan is not allowed"),
    ('whisker_sim', 'whisk_generator', {'amplitude': 10.0}, "parameter 'amplitude' = 10 is not allowed"),
    (
        'whisker_sim',
        'whisk_generator',
        {'amplitude': 1.0, 'setpoint': 0.6},
        'leaves the whisking range [-0.8, 0.8] rad',
    ),
    ('xy_stage', 'xy_stage', {'command_latency': -1.0}, "parameter 'command_latency' = -1 is not allowed"),
    ('xy_stage', 'mi_controller', {'threshold': -0.5}, "parameter 'threshold' = -0.5 is not allowed"),
    (
        'xy_stage',
        'mi_controller',
        {'retract_mode': 'sideways'},
        "parameter 'retract_mode' = 'sideways' is not allowed: must be one of reverse, target",
    ),
    ('whisker_perception', 'decision', {'threshold': 2.0}, "parameter 'threshold' = 2 is not allowed"),
    ('whisker_perception', 'decision', {'buffer_s': math.inf}, "parameter 'buffer_s' = inf is not allowed"),
    ('whisker_perception', 'decision', {'model_path': '/nonexistent/model.npz'}, '/nonexistent/model.npz'),
    ('whisker_bringup', 'recorder', {'compression': 'gzip'}, "parameter 'compression' = 'gzip' is not allowed"),
    ('whisker_bringup', 'player', {'rate': -1.0}, "parameter 'rate' = -1 is not allowed"),
]


def test_bad_start_parameters_exit_2_with_one_line_naming_them(graph):
    """All started at once (each a separate process); each must say what is wrong in one line."""
    nodes = [
        (graph.start(pkg, exe, name=f'{exe}_{i}', params=params), expected)
        for i, (pkg, exe, params, expected) in enumerate(BAD_START_PARAMETERS)
    ]
    problems = []
    for node, expected in nodes:
        code = node.process.wait(timeout=120)
        out = node.output()
        lines = [line for line in out.splitlines() if line.strip()]
        if (
            code != 2
            or 'Traceback' in out
            or len(lines) != 1
            or expected not in lines[0]
            or not lines[0].startswith('[')
        ):
            problems.append(f'{" ".join(node.cmd)}: exit {code}, output:\n{out}')
    assert not problems, '\n\n'.join(problems)


def _set(probe, node: str, **values) -> list:
    request = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    return probe.call(SetParameters, f'/{node}/set_parameters', request, timeout=60).results


def _get(probe, node: str, name: str):
    reply = probe.call(GetParameters, f'/{node}/get_parameters', GetParameters.Request(names=[name]), timeout=60)
    return reply.values[0]


def test_run_time_parameters_are_checked_by_the_same_rules(graph, probe):
    graph.start('whisker_sim', 'sim', params={'start_paused': True})
    graph.start('whisker_sim', 'whisk_generator')
    graph.start('xy_stage', 'xy_stage')
    graph.start('xy_stage', 'mi_controller')
    graph.start('whisker_perception', 'decision')  # the installed reference model by default

    def rejected(node: str, expected: str, **values) -> None:
        (result,) = _set(probe, node, **values)
        assert not result.successful and expected in result.reason, (node, values, result.reason)

    rejected('xy_stage', 'read-only', command_latency=-1.0)
    rejected('mi_controller', 'read-only', threshold=-0.5)
    rejected('mi_controller', 'read-only', retract_mode='sideways')
    rejected('sim', 'read-only', rig='stage')
    rejected('sim', 'out of range', real_time_factor=math.nan)
    rejected('whisk_generator', 'out of range', amplitude=10.0)
    rejected('whisk_generator', "parameter 'mode' must be one of open_loop, contact_modulated", mode='sideways')
    rejected('decision', 'out of range', buffer_s=math.inf)
    rejected('decision', 'out of range', buffer_s=1e300)
    rejected('decision', 'must be one of tracking, lepora2012', method='best')

    # Within the rules: accepted, integers stored as floats.
    assert all(r.successful for r in _set(probe, 'whisk_generator', amplitude=1.0))
    rejected('whisk_generator', 'leaves the whisking range', setpoint=0.6)  # +- 0.5 rad beyond 0.8
    assert all(r.successful for r in _set(probe, 'decision', buffer_s=5))
    value = _get(probe, 'decision', 'buffer_s')
    assert value.type == ParameterType.PARAMETER_DOUBLE and value.double_value == 5.0
    assert all(r.successful for r in _set(probe, 'sim', real_time_factor=2))
    assert _get(probe, 'sim', 'real_time_factor').double_value == 2.0
    assert all(node.alive() for node in graph.nodes), graph.logs()


def test_integers_are_accepted_for_floats_at_start(graph, probe):
    from whisker_interfaces.msg import WhiskerDeflection

    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    sim = graph.start('whisker_sim', 'sim', params={'real_time_factor': 0, 'timestep': 0})
    assert 'real_time_factor:=0' in sim.cmd and 'timestep:=0' in sim.cmd  # YAML integers
    decision = graph.start('whisker_perception', 'decision', params={'threshold': 0, 'motion_noise': 0})
    probe.wait_for('whiskers/deflection', count=20, timeout=60, graph=graph)
    # No model_path: the reference model installed with the package (what demo.launch.py runs).
    from whisker_perception.histogram_model import HistogramModel
    from whisker_perception.node_common import REFERENCE_MODEL_NAME, reference_model_path

    said = f'{REFERENCE_MODEL_NAME}: {HistogramModel.load(reference_model_path()).n_classes} classes'
    assert wait_until(lambda: said in decision.output(), timeout=60), decision.output()


def _ctrl_c(node) -> None:
    """A terminal's Ctrl-C under ros2 launch: SIGINT to the process group, then launch's own SIGINT
    once the node is shutting down."""
    os.killpg(node.pid, signal.SIGINT)
    wait_until(lambda: 'shutting down' in node.output() or not node.alive(), timeout=5.0)
    if node.alive():
        os.killpg(node.pid, signal.SIGINT)


def _hammer_ctrl_c(node, *, timeout: float = 30.0) -> int:
    """Ctrl-C pressed again and again (every 20 ms) until the node has exited: its exit code.

    Every moment of the shutdown gets a signal: the cleanup, and the interpreter's teardown after it."""
    deadline = time.monotonic() + timeout
    while node.alive() and time.monotonic() < deadline:
        try:
            os.killpg(node.pid, signal.SIGINT)
        except ProcessLookupError:
            break
        time.sleep(0.02)
    return node.process.wait(timeout=10)


def test_ctrl_c_twice_ends_every_node_cleanly_and_the_bag_is_complete(graph, probe, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray

    from whisker_bringup.bag import open_bag
    from whisker_common.qos import COMMAND
    from whisker_interfaces.msg import WhiskerDeflection

    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    probe.subscribe('/diagnostics', DiagnosticArray, COMMAND)
    bag = tmp_path / 'bag'
    sim = graph.start('whisker_sim', 'sim', params={'real_time_factor': 1.0})
    generator = graph.start('whisker_sim', 'whisk_generator')
    recorder = graph.start(
        'whisker_bringup',
        'recorder',
        args=[str(bag)],
        params={'topics': ['whiskers/deflection', '/clock'], 'use_sim_time': True, 'diagnostics_period': 0.2},
    )

    def recorder_wrote() -> bool:  # its own report, not the probe's count: discovery can lag under load
        return int(diagnostics_report(probe, recorder, 'recorder: bag').get('messages_written', 0)) > 0

    probe.wait_for('whiskers/deflection', count=20, timeout=60, graph=graph)
    assert wait_until(recorder_wrote, timeout=60), recorder.output()
    _ctrl_c(recorder)
    _ctrl_c(sim)
    codes = {'generator': _hammer_ctrl_c(generator)}
    for node in (recorder, generator, sim):
        assert node.process.wait(timeout=30) == 0, (codes, node.output())
        assert 'Traceback' not in node.output() and 'KeyboardInterrupt' not in node.output(), node.output()
    assert (bag / 'metadata.yaml').is_file(), recorder.output()
    assert open_bag(bag).metadata.message_count > 0


PARENT = textwrap.dedent("""
    import os, subprocess, sys, time
    env = dict(os.environ)
    env.pop('WHISKER_LAUNCHER_PID', None)          # started as ros2 run / ros2 launch would start it
    child = subprocess.Popen(sys.argv[1:], env=env)
    print(child.pid, flush=True)
    child.wait()
""")


@pytest.mark.parametrize('how', [signal.SIGKILL, signal.SIGTERM], ids=['SIGKILL', 'SIGTERM'])
def test_node_ends_with_a_parent_that_is_not_the_launcher(graph, probe, how, tmp_path):
    from whisker_interfaces.msg import WhiskerDeflection

    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    sim = str(package_executable('whisker_sim', 'sim'))
    parent = graph.start_command(
        'parent', [sys.executable, '-c', PARENT, sim, '--ros-args', '-p', 'real_time_factor:=1.0']
    )
    assert wait_until(lambda: parent.output().split('\n')[0].strip().isdigit(), timeout=30), parent.output()
    child = int(parent.output().split('\n')[0])
    probe.wait_for('whiskers/deflection', count=5, timeout=60, graph=graph)
    os.kill(parent.pid, how)  # the parent only: the node is not told
    parent.process.wait(timeout=10)

    def gone() -> bool:
        try:
            with open(f'/proc/{child}/stat') as stat:
                return stat.read().rsplit(')', 1)[1].split()[0] == 'Z'
        except FileNotFoundError:
            return True

    ended = wait_until(gone, timeout=20)
    if not ended:
        subprocess.run(['kill', '-9', str(child)], check=False)
    assert ended, f'node {child} outlived its parent\n{parent.output()}'
    assert 'shutting down: parent process' in parent.output(), parent.output()


def test_sim_and_recorder_report_on_diagnostics(graph, probe, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray

    from whisker_common.qos import COMMAND
    from whisker_interfaces.msg import ArmCommand

    probe.subscribe('/diagnostics', DiagnosticArray, COMMAND)
    graph.start('whisker_sim', 'sim', params={'real_time_factor': 1.0, 'diagnostics_period': 0.5})
    graph.start(
        'whisker_bringup',
        'recorder',
        args=[str(tmp_path / 'bag')],
        params={'topics': ['whiskers/deflection'], 'diagnostics_period': 0.5},
    )

    def statuses(name: str) -> list:
        return [s for m in probe.messages('/diagnostics') for s in m.status if s.name == name]

    probe.wait_for(
        '/diagnostics',
        timeout=60,
        graph=graph,
        predicate=lambda _: len(statuses('sim: physics')) >= 3 and statuses('recorder: bag'),
    )
    arm = probe.publisher(ArmCommand, 'arm/command')
    assert wait_until(lambda: arm.get_subscription_count() >= 1, timeout=30)
    bad = ArmCommand()
    bad.target.x, bad.target.y, bad.target.z, bad.max_speed = 9.0, 0.0, 0.1, 0.1  # outside the workspace
    arm.publish(bad)
    assert arm.wait_for_all_acked()

    def values(status) -> dict[str, str]:
        return {kv.key: kv.value for kv in status.values}

    probe.wait_for(
        '/diagnostics',
        timeout=30,
        graph=graph,
        predicate=lambda _: int(values(statuses('sim: physics')[-1])['rejected_commands']) >= 1,
    )
    sim = values(statuses('sim: physics')[-1])
    assert float(sim['real_time_factor_requested']) == 1.0
    assert 0.2 < float(sim['real_time_factor_achieved']) < 1.5, sim  # paced at 1 (a loaded machine: slower)
    assert sim['physics_warnings'] == '0' and statuses('sim: physics')[-1].hardware_id == '/sim'
    probe.wait_for(
        '/diagnostics',
        timeout=30,
        graph=graph,
        predicate=lambda _: int(values(statuses('recorder: bag')[-1])['messages_written']) > 0,
    )
    rec = values(statuses('recorder: bag')[-1])
    assert int(rec['free_bytes']) > 0 and rec['messages_dropped'] == '0' and float(rec['lag_s']) >= 0.0, rec
