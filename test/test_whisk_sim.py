"""Sim and whisk_generator together: 2 Hz whisking gives 2 deflection cycles per second."""

from __future__ import annotations

import numpy as np

from whisker_common.stamps import time_ns
from whisker_interfaces.msg import WhiskCycle, WhiskerDeflection
from whisker_sim.messages import deflection_arrays

MS = 1_000_000


def upward_crossings(signal, low, high):
    """Count rises from below ``low`` to above ``high`` (hysteresis against noise)."""
    armed, count = False, 0
    for value in signal:
        if value < low:
            armed = True
        elif value > high and armed:
            count += 1
            armed = False
    return count


def test_2hz_whisking_gives_two_deflection_cycles_per_second(graph, probe):
    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    probe.subscribe('whisk/cycle', WhiskCycle)
    graph.start('whisker_sim', 'sim', params={'real_time_factor': 1.0})
    graph.start('whisker_sim', 'whisk_generator', params={'frequency': 2.0})

    # Discovery may match the probe's deflection subscription later than its cycle subscription:
    # use the first 5 whole whisks (not cycle 0) after the first deflection sample received.
    def first_received_ns() -> int | None:
        msgs = probe.messages('whiskers/deflection')
        return time_ns(msgs[0].header.stamp) if msgs else None

    def cycle_table(msgs):
        """{index: (start, end)} of the generator's latest plan (a clock jump back restarts it)."""
        table: dict[int, list[int | None]] = {}
        for m in msgs:
            if m.event == WhiskCycle.EVENT_CYCLE_START:
                if m.index in table or any(i > m.index for i in table):
                    table = {}
                table[m.index] = [time_ns(m.cycle_start), None]
            elif m.event == WhiskCycle.EVENT_CYCLE_END and m.index in table:
                table[m.index][1] = time_ns(m.cycle_end)
        return table

    def window_ready(msgs) -> bool:
        return choose(cycle_table(msgs)) is not None

    def choose(table):
        t_first = first_received_ns()
        if t_first is None:
            return None
        for i in sorted(table):
            if i >= 1 and table[i][0] >= t_first and i + 4 in table and table[i + 4][1] is not None:
                return table[i][0], table[i + 4][1]
        return None

    cycles = probe.wait_for('whisk/cycle', timeout=120, graph=graph, predicate=window_ready)
    t0, t1 = choose(cycle_table(cycles))
    assert t1 - t0 == 2500 * MS
    # Cycle events may arrive before the deflection samples of the same time: wait for those.
    probe.wait_for(
        'whiskers/deflection',
        timeout=60,
        graph=graph,
        predicate=lambda msgs: (
            bool(msgs)
            and (time_ns(msgs[-1].header.stamp) + msgs[-1].num_samples * round(msgs[-1].sample_period * 1e9) >= t1)
        ),
    )
    stamps, hall = [], []
    for m in probe.messages('whiskers/deflection'):
        stamps.append(time_ns(m.header.stamp) + np.arange(m.num_samples) * round(m.sample_period * 1e9))
        hall.append(deflection_arrays(m))
    stamps, hall = np.concatenate(stamps), np.concatenate(hall)
    window = (stamps >= t0) & (stamps < t1)
    assert np.count_nonzero(window) == 2500, (
        f'whisks {t0 / 1e9:.3f}-{t1 / 1e9:.3f} s, samples {stamps.min() / 1e9:.3f}-{stamps.max() / 1e9:.3f} s '
        f'({stamps.size} received)'
    )
    x = hall[window][:, :, 0]  # in-plane axis, every whisker
    swing = np.percentile(x, 99, axis=0) - np.percentile(x, 1, axis=0)
    w = int(np.argmax(swing))
    assert swing[w] > 0.1, f'no whisker deflects: swings {swing} V'
    lo, hi = np.percentile(x[:, w], [10, 90])
    crossings = upward_crossings(x[:, w], lo + 0.25 * (hi - lo), lo + 0.75 * (hi - lo))
    assert crossings == 5, f'{crossings} deflection cycles in 2.5 s of 2 Hz whisking'
