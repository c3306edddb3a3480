"""Contact-modulated whisking on the G1 rig with the real ``mi_controller``, over real processes.

``sim`` (G1, hemicylinder_50) + ``whisk_generator`` + ``mi_controller`` (``retract: false``,
watching r0w2, a whisker whose tip reaches the object's top near the end of each protraction).
The generator first whisks open loop; then its ``mode`` is switched to ``contact_modulated`` at run
time, so both regimes run at the same amplitude on the same scene. With contact modulation each
protraction must end on the contact (EVENT_PROTRACTION_END with ``contact_terminated`` before the
planned retraction start, a few ms after the MI onset), and the protraction angle reached
(``r0w2_protraction`` in ``whiskers/joint_states``) and the deflection peak must be smaller than
in open-loop whisking.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState

from whisker_common.qos import COMMAND
from whisker_common.stamps import time_ns
from whisker_interfaces.msg import ContactEvent, WhiskCycle, WhiskerDeflection
from whisker_interfaces.srv import SetPause
from whisker_sim.messages import deflection_arrays

pytestmark = pytest.mark.timeout(180)

WHISKER = 'r0w2'
AMPLITUDE = 0.5  # [rad] peak to peak, set-point 0: the open-loop protraction reaches +0.25 rad
THRESHOLD = 0.05  # [V] Hall noise is about 1 mV
CYCLES = 3  # whisks compared in each regime
# Half real time: the reflex loop (deflection -> mi_controller -> generator -> trajectory -> sim)
# takes wall-clock time, which a loaded machine stretches; at half speed it costs half as much
# simulated time, so the protraction ends within a few ms of the contact.
RTF = 0.25


def _cycles(probe, event: int, since_ns: int) -> dict[int, WhiskCycle]:
    return {
        m.index: m for m in probe.messages('whisk/cycle') if m.event == event and time_ns(m.cycle_start) >= since_ns
    }


def _wait_cycles(probe, graph, since_ns: int, n: int) -> None:
    probe.wait_for(
        'whisk/cycle',
        timeout=90,
        graph=graph,
        predicate=lambda _: len(_cycles(probe, WhiskCycle.EVENT_CYCLE_END, since_ns)) >= n,
    )


def _latest_sample_ns(probe) -> int:
    m = probe.messages('whiskers/deflection')[-1]
    return time_ns(m.header.stamp) + (m.num_samples - 1) * round(m.sample_period * 1e9)


def _per_cycle(probe, cycles: list[WhiskCycle], w: int, rest_cycles: list[WhiskCycle]) -> list[tuple[float, float]]:
    """(largest protraction angle [rad], largest deflection magnitude [V]) of each cycle.

    The resting output is the median over the last 150 ms of the ``rest_cycles``, when the
    retracted whisker is off the object.
    """
    js = probe.messages('whiskers/joint_states')
    j = list(js[0].name).index(f'{WHISKER}_protraction')
    tj = np.array([time_ns(m.header.stamp) for m in js])
    angle = np.array([m.position[j] for m in js])
    msgs = probe.messages('whiskers/deflection')
    period = round(msgs[0].sample_period * 1e9)
    th = np.concatenate([time_ns(m.header.stamp) + np.arange(m.num_samples) * period for m in msgs])
    hall = np.concatenate([deflection_arrays(m) for m in msgs])[:, w]
    off = np.zeros(th.size, dtype=bool)
    for c in rest_cycles:
        off |= (th >= time_ns(c.cycle_end) - 150_000_000) & (th < time_ns(c.cycle_end))
    mag = np.hypot(*(hall - np.median(hall[off], axis=0)).T)
    out = []
    for c in cycles:
        a = angle[(tj >= time_ns(c.cycle_start)) & (tj < time_ns(c.cycle_end))]
        m = mag[(th >= time_ns(c.cycle_start)) & (th < time_ns(c.cycle_end))]
        # (A probe busy on a loaded machine may miss a few messages; the maxima do not need all.)
        assert a.size >= 35 and m.size >= 400, f'cycle {c.index}: {a.size} joint states, {m.size} samples'
        out.append((float(a.max()), float(m.max())))
    return out


def test_protraction_ends_on_contact_and_reaches_less_than_open_loop(graph, probe):
    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    probe.subscribe('whiskers/joint_states', JointState)
    probe.subscribe('whisk/cycle', WhiskCycle, qos=COMMAND)
    probe.subscribe('mi/contact', ContactEvent, qos=COMMAND)
    # The sim starts paused, and runs once the other nodes listen: the MI detector's resting output
    # (its first 200 samples) is then the whisker before whisking starts, off the object.
    graph.start(
        'whisker_sim',
        'sim',
        params={
            'rig': 'g1',
            'object': 'hemicylinder_50',
            'real_time_factor': RTF,
            'marker_rate': 0.0,
            'start_paused': True,
        },
    )
    graph.start(
        'whisker_sim',
        'whisk_generator',
        params={'mode': 'open_loop', 'amplitude': AMPLITUDE, 'setpoint': 0.0, 'frequency': 2.0},
    )
    graph.start(
        'xy_stage',
        'mi_controller',
        params={'use_sim_time': True, 'retract': False, 'whisker': WHISKER, 'threshold': THRESHOLD},
    )
    deadline = time.monotonic() + 90
    while not (
        probe.node.count_subscribers('whiskers/deflection') >= 2
        and probe.node.count_subscribers('/clock') >= 2
        and probe.node.count_publishers('whisk/trajectory') >= 1
    ):
        assert time.monotonic() < deadline and all(n.alive() for n in graph.nodes), graph.logs()
        time.sleep(0.1)
    assert probe.call(SetPause, 'sim/set_pause', SetPause.Request(pause=False)).success
    probe.wait_for('whiskers/joint_states', count=5, timeout=90, graph=graph)
    probe.wait_for('mi/contact', count=2, timeout=90, graph=graph)
    w = list(probe.messages('whiskers/deflection')[-1].whisker_names).index(WHISKER)

    # Open loop: CYCLES whole whisks with joint states.
    t_open = _latest_sample_ns(probe)
    _wait_cycles(probe, graph, t_open, CYCLES)
    req = SetParameters.Request(
        parameters=[
            ParameterMsg(
                name='mode', value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value='contact_modulated')
            )
        ]
    )
    assert probe.call(SetParameters, 'whisk_generator/set_parameters', req).results[0].successful
    # The probe's newest sample lags the generator's clock: the cycle under way is left out.
    t_switch = _latest_sample_ns(probe)
    t_closed = t_switch + 500_000_000
    _wait_cycles(probe, graph, t_closed, CYCLES)

    planned = _cycles(probe, WhiskCycle.EVENT_CYCLE_START, t_open)
    prot_end = _cycles(probe, WhiskCycle.EVENT_PROTRACTION_END, t_open)
    ends = _cycles(probe, WhiskCycle.EVENT_CYCLE_END, t_open)
    complete = sorted(set(planned) & set(prot_end) & set(ends))
    open_loop = [i for i in complete if time_ns(ends[i].cycle_end) <= t_switch]
    closed_loop = [i for i in complete if time_ns(planned[i].cycle_start) >= t_closed]
    assert len(open_loop) >= CYCLES - 1 and len(closed_loop) >= CYCLES, (open_loop, closed_loop)
    onsets = [time_ns(c.onset) for c in probe.messages('mi/contact') if c.kind == ContactEvent.KIND_ONSET]

    # Open loop: the protraction runs its planned course although the whisker touches (MI onsets
    # are published, the generator ignores them).
    for i in open_loop:
        assert not prot_end[i].contact_terminated
        assert time_ns(prot_end[i].retraction_start) == time_ns(planned[i].retraction_start)
        assert any(time_ns(planned[i].cycle_start) <= t < time_ns(planned[i].retraction_start) for t in onsets), i
    # Contact-modulated: protraction ends on the MI onset, before the planned retraction start.
    lead = []
    for i in closed_loop:
        end = prot_end[i]
        t_planned = time_ns(planned[i].retraction_start)
        t_end = time_ns(end.retraction_start)
        assert end.contact_terminated and ends[i].contact_terminated
        # The generator ends the protraction when the MI onset reaches it, stamped with the latest
        # /clock it has seen, which may be a tick or two before the onset's own stamp.
        near = [t for t in onsets if -30_000_000 <= t_end - t <= 50_000_000]
        assert near and time_ns(planned[i].cycle_start) <= near[0] < t_planned, (
            f'cycle {i} ({time_ns(planned[i].cycle_start)} ns): protraction end {t_end} ns not at an MI onset {onsets}'
        )
        assert t_end < t_planned - 20_000_000
        lead.append((t_planned - t_end) * 1e-6)

    rest = [ends[i] for i in open_loop]
    opened = _per_cycle(probe, [ends[i] for i in open_loop], w, rest)
    closed = _per_cycle(probe, [ends[i] for i in closed_loop], w, rest)
    print(
        f'open loop (angle rad, peak V): {opened}; contact modulated: {closed}; '
        f'protraction ended {lead} ms before the plan'
    )
    # Open loop reaches the planned +amplitude/2; contact modulation stops clearly short of it ...
    assert all(a == pytest.approx(AMPLITUDE / 2, abs=0.03) for a, _ in opened)
    assert max(a for a, _ in closed) < min(a for a, _ in opened) - 0.05
    # ... and the whisker is bent less: minimal impingement.
    assert np.mean([m for _, m in closed]) < 0.8 * np.mean([m for _, m in opened]), (opened, closed)
    assert min(m for _, m in closed) > THRESHOLD  # it still touched every time
