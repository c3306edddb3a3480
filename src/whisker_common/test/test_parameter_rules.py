"""Parameter rules: every package's rules match its defaults, and values are checked as documented."""

from __future__ import annotations

import math

import pytest

from whisker_common.parameters import ParameterError, ParameterRule, load_rules, validate_values

NODES = {
    'whisker_sim': ['sim', 'whisk_generator'],
    'xy_stage': ['xy_stage', 'mi_controller', 'trial_runner'],
    'whisker_perception': ['decision', 'template_classifier'],
    'whisker_bringup': ['recorder', 'player', 'sweep'],
}


@pytest.mark.parametrize(('package', 'node'), [(p, n) for p, nodes in NODES.items() for n in nodes])
def test_every_default_has_a_rule_it_obeys(package, node):
    rules = load_rules(package, node)  # raises on a missing/extra rule or a broken default
    assert rules and all(r.description for r in rules.values())
    assert validate_values(rules, {}) == {name: r.default for name, r in rules.items()}


def rule(default, **kwargs) -> ParameterRule:
    return ParameterRule(node='n', name='p', default=default, description='d', **kwargs)


def test_numbers_are_finite_and_in_range_with_an_optional_zero():
    r = rule(0.0, low=1e-5, high=1e-3, allow_zero=True, unit='s')
    assert r.validate(0) == 0.0 and isinstance(r.validate(0), float)  # an integer for a float
    assert r.validate(2e-4) == 2e-4
    for bad in (math.nan, math.inf, -1.0, 0.01, 'x', True):
        with pytest.raises(
            ParameterError,
            match=r"n: parameter 'p' = .* is not allowed: must be a finite number "
            r'in \[1e-05, 0.001\] or 0 \[s\]',
        ):
            r.validate(bad)


def test_integers_strings_and_lists():
    seed = rule(0, low=0, high=2**32 - 1)
    assert seed.validate(7) == 7
    with pytest.raises(ParameterError, match=r'must be an integer in \[0, 4294967295\]'):
        seed.validate(-1)
    with pytest.raises(ParameterError):
        seed.validate(1.5)
    mode = rule('a', choices=('a', 'b'))
    with pytest.raises(ParameterError, match='must be one of a, b'):
        mode.validate('c')
    axis = rule([0.0, 0.0, 0.0], low=-1.0, high=1.0, length=3)
    assert axis.validate([1, 0, 0]) == [1.0, 0.0, 0.0]
    with pytest.raises(ParameterError, match=r'got 2 values'):
        axis.validate([1.0, 0.0])
    with pytest.raises(ParameterError, match=r'\(2 is not\)'):
        axis.validate([2.0, 0.0, 0.0])


def test_a_default_breaking_its_rule_or_an_unknown_value_name_is_refused():
    with pytest.raises(ValueError, match='breaks its own rule'):
        rule(5.0, low=0.0, high=1.0)
    with pytest.raises(ParameterError, match='unknown parameter'):
        validate_values({'p': rule(1.0)}, {'q': 2.0})
