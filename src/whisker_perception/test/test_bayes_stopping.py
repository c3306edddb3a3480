import numpy as np
import pytest

from whisker_perception import bayes
from whisker_perception.stopping import NULL_CLASS, StoppingRule


def test_update_from_uniform_prior_eqs_1_2():
    sb = bayes.SequentialBayes(2)
    np.testing.assert_allclose(sb.posterior, [0.5, 0.5])
    post = sb.update(np.log([0.8, 0.2]))
    np.testing.assert_allclose(post, [0.8, 0.2])
    post = sb.update(np.log([0.8, 0.2]))
    np.testing.assert_allclose(post, [0.64 / 0.68, 0.04 / 0.68])
    assert sb.whisks == 2


def test_update_is_stable_for_tiny_likelihoods():
    lp = bayes.uniform_log_prior(3)
    for _ in range(100):
        lp, _marginal = bayes.update(lp, np.array([-1000.0, -1001.0, -1e6]))
    p = np.exp(lp)
    # after 100 whisks the ratio of the first two is e^100: posterior of class 1 = 1/(1+e^100)
    assert p[1] == pytest.approx(1 / (1 + np.exp(100)), rel=1e-9)
    assert p.sum() == pytest.approx(1.0) and p[2] == 0.0


def test_interrogation_decides_map_after_n_whisks():
    r = StoppingRule(paradigm='interrogation', interrogation_whisks=3)
    assert r.check([0.1, 0.9], 2) is None
    assert r.check([0.6, 0.4], 3) == 0


def test_free_response_threshold_deadline_forced_and_unforced():
    r = StoppingRule(paradigm='free_response', threshold=0.8, deadline_whisks=5, forced=False)
    assert r.check([0.2, 0.8], 1) is None  # strictly greater than p
    assert r.check([0.19, 0.81], 1) == 1
    assert r.check([0.3, 0.7], 5) == NULL_CLASS
    forced = StoppingRule(paradigm='free_response', threshold=0.8, deadline_whisks=5, forced=True)
    assert forced.check([0.3, 0.7], 4) is None
    assert forced.check([0.3, 0.7], 5) == 1
    no_deadline = StoppingRule(paradigm='free_response', threshold=0.8, deadline_whisks=0)
    assert no_deadline.check([0.3, 0.7], 10_000) is None


@pytest.mark.parametrize(
    'kwargs, message',
    [
        ({'paradigm': 'guess'}, 'paradigm must be one of'),
        ({'threshold': 1.0}, r'threshold must be in \[0, 1\)'),
        ({'interrogation_whisks': 0}, 'interrogation_whisks must be >= 1'),
        ({'deadline_whisks': -1}, 'deadline_whisks must be >= 0'),
    ],
)
def test_invalid_rules_are_rejected_with_reason(kwargs, message):
    with pytest.raises(ValueError, match=message):
        StoppingRule(**kwargs)
