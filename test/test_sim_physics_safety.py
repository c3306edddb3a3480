"""No accepted whisk command destabilises the sim node's physics, and any physics warning is loud.

* The in-range swing +0.8 -> -0.8 rad due 1 ms later (which made MuJoCo diverge, reset the state
  silently and jump the Hall output by 2.5 V) is followed at the G1 motors' speed and
  acceleration limits: no physics warning, no jump larger than normal whisking.
* With motors that have no such limits (a robot description without them, in effect), the same
  command does diverge, and the node says so: an ERROR in its log with MuJoCo's message and an
  ERROR status on ``/diagnostics``; MuJoCo writes no ``MUJOCO_LOG.TXT`` into the working directory.
"""

from __future__ import annotations

import shlex
from pathlib import Path

import numpy as np
import yaml
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from ros_harness import node_command, wait_until
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from whisker_common.package_files import config_file
from whisker_common.qos import CLOCK, COMMAND
from whisker_interfaces.msg import WhiskerDeflection


def _swing(now_ns: int, ramp_ms: int = 1) -> JointTrajectory:
    """Protract to +0.8 rad (held 0.3 s), then -0.8 rad due ``ramp_ms`` later (both in range)."""
    start = now_ns + 200_000_000
    msg = JointTrajectory(joint_names=['whisk'])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(start, 1_000_000_000)
    for offset_ms, angle in ((0, 0.8), (300, 0.8), (300 + ramp_ms, -0.8), (800, -0.8)):
        sec, rem = divmod(offset_ms * 1_000_000, 1_000_000_000)
        msg.points.append(JointTrajectoryPoint(positions=[angle], time_from_start=Duration(sec=sec, nanosec=rem)))
    return msg


def _swing_and_watch(graph, probe, sim) -> np.ndarray:
    """Send the swing once the sim runs; the Hall x/y samples of whisker 0 over the next second."""
    probe.subscribe('/clock', Clock, CLOCK)
    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    probe.subscribe('/diagnostics', DiagnosticArray, COMMAND)
    clock = probe.wait_for('/clock', count=10, timeout=60, graph=graph)[-1].clock
    pub = probe.publisher(JointTrajectory, 'whisk/trajectory')
    assert wait_until(lambda: pub.get_subscription_count() >= 1, timeout=30), sim.output()
    now = clock.sec * 1_000_000_000 + clock.nanosec
    pub.publish(_swing(now))
    assert pub.wait_for_all_acked()
    end = now + 1_500_000_000
    msgs = probe.wait_for(
        'whiskers/deflection',
        timeout=60,
        graph=graph,
        predicate=lambda ms: ms and (ms[-1].header.stamp.sec * 1_000_000_000 + ms[-1].header.stamp.nanosec) > end,
    )
    names = len(msgs[0].whisker_names)
    x = np.concatenate([np.asarray(m.hall_x)[0::names] for m in msgs])
    y = np.concatenate([np.asarray(m.hall_y)[0::names] for m in msgs])
    return np.hypot(np.diff(x), np.diff(y))


def _physics_statuses(probe) -> list:
    return [s for m in probe.messages('/diagnostics') for s in m.status if s.name == 'sim: physics']


def test_a_1_ms_full_range_swing_is_followed_at_the_motor_limits(graph, probe):
    sim = graph.start(
        'whisker_sim',
        'sim',
        params={'real_time_factor': 1.0, 'diagnostics_period': 0.5, 'variability_profile': 'ideal'},
    )
    jumps = _swing_and_watch(graph, probe, sim)
    assert jumps.max() < 1.0, jumps.max()  # 2.5 V and more when MuJoCo diverged
    statuses = probe.wait_for(
        '/diagnostics', timeout=30, graph=graph, predicate=lambda _: len(_physics_statuses(probe)) >= 2
    )
    # No physics warning in any report (a report may still say WARN if a loaded machine kept the
    # sim below its real-time factor for a while: that is not the physics).
    reports = _physics_statuses(probe)
    assert statuses and all(s.level != DiagnosticStatus.ERROR for s in reports), sim.output()
    assert all({kv.key: kv.value for kv in s.values}['physics_warnings'] == '0' for s in reports)
    assert 'physics:' not in sim.output() and 'MuJoCo:' not in sim.output(), sim.output()


def test_a_diverging_solve_is_an_error_in_the_log_and_on_diagnostics(graph, probe, tmp_path):
    robot = yaml.safe_load(config_file('whisker_sim', 'robot.yaml').read_text())
    robot['g1_rig']['whisking'].update(max_speed=1.0e6, max_acceleration=1.0e12)  # motors without limits
    robot_file = tmp_path / 'unlimited_robot.yaml'
    robot_file.write_text(yaml.safe_dump(robot))
    workdir = tmp_path / 'cwd'
    workdir.mkdir()
    cmd = node_command(
        'whisker_sim',
        'sim',
        params={
            'real_time_factor': 1.0,
            'diagnostics_period': 0.5,
            'variability_profile': 'ideal',
            'robot_config': str(robot_file),
        },
    )
    sim = graph.start_command('sim', ['bash', '-c', f'cd {shlex.quote(str(workdir))} && exec {shlex.join(cmd)}'])
    _swing_and_watch(graph, probe, sim)
    assert wait_until(lambda: 'physics: MuJoCo mjWARN_BADQACC' in sim.output(), timeout=30), sim.output()
    errors = [line for line in sim.output().splitlines() if line.startswith('[ERROR]')]
    assert any('MuJoCo:' in line and 'QACC' in line for line in errors), sim.output()
    probe.wait_for(
        '/diagnostics',
        timeout=30,
        graph=graph,
        predicate=lambda _: any(
            s.level == DiagnosticStatus.ERROR and 'mjWARN_BADQACC' in s.message for s in _physics_statuses(probe)
        ),
    )
    assert not list(Path(workdir).iterdir()), list(Path(workdir).iterdir())  # no MUJOCO_LOG.TXT
    assert sim.alive()
