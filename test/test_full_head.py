"""The full G1 head (rows: 6, 24 whiskers) on real topics: the sim node names every whisker on
whiskers/deflection, and the decision node (the reference model, trained on row 0's four) scores
the 24-whisker stream through its own whiskers."""

from __future__ import annotations

import numpy as np
import pytest

from whisker_common.qos import COMMAND
from whisker_interfaces.msg import Posterior, WhiskerDeflection
from whisker_sim.messages import deflection_arrays

FULL_HEAD = [f'r{r}w{k}' for r in range(6) for k in range(4)]


def test_six_rows_stream_24_named_whiskers_and_the_decision_node_scores_its_own(graph, probe):
    from whisker_perception.histogram_model import HistogramModel
    from whisker_perception.node_common import reference_model_path

    model = HistogramModel.load(reference_model_path())
    assert set(model.whisker_names) < set(FULL_HEAD)  # row 0's four
    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    probe.subscribe('perception/posterior', Posterior, COMMAND)
    graph.start('whisker_sim', 'sim', params={'rows': 6, 'real_time_factor': 1.0, 'marker_rate': 0.0})
    graph.start('whisker_sim', 'whisk_generator', params={'use_sim_time': True})
    decision = graph.start(
        'whisker_perception',
        'decision',
        params={'paradigm': 'interrogation', 'interrogation_whisks': 1, 'use_sim_time': True},
    )
    msgs = probe.wait_for('whiskers/deflection', count=5, timeout=60, graph=graph)
    assert all(list(m.whisker_names) == FULL_HEAD for m in msgs)
    hall = deflection_arrays(msgs[-1])
    assert hall.shape == (10, 24, 2) and np.all(np.abs(hall - 2.5) < 1.0)
    # A posterior per whisk from the 24-whisker stream: the node picked the model's whiskers.
    posteriors = probe.wait_for('perception/posterior', count=2, timeout=60, graph=graph)
    assert decision.alive(), decision.output()
    assert sum(posteriors[-1].probabilities) == pytest.approx(1.0)
    assert list(posteriors[-1].class_names) == list(model.classes.names)
    assert "the deflection stream has 24 whiskers; scoring the model's ['r0w0', 'r0w1', 'r0w2', 'r0w3']" in (
        decision.output()
    )
