"""Parameter rules: what each node parameter means and which values it accepts. ROS-free.

Each node package keeps two files in ``config/``:

* ``defaults.yaml``: the default values, in the ``<node>: {ros__parameters: {...}}`` layout that
  ``--params-file`` and launch files use (the one source of the values);
* ``parameters.yaml``: one rule per parameter, ``<node>: {<name>: {description, unit, range,
  choices, read_only, ...}}`` (the one source of what is allowed).

:func:`load_rules` joins them into :class:`ParameterRule` objects; a default without a rule, or a
rule without a default, is an error, so neither file can drift from the other. The same rules
validate a value at start, at run time (``ros2 param set``) and in tools that read the defaults
without ROS, and they give the ROS parameter descriptors (:mod:`whisker_common.node_parameters`).

Rule keys (all optional but ``description``):

``description``
    What the parameter does (shown by ``ros2 param describe``).
``unit``
    Its unit, e.g. ``s``, ``m/s``, ``V``, ``rad``.
``range``
    ``[low, high]``, both included, for numbers and for every element of a number list.
``choices``
    The allowed strings.
``read_only``
    True when the node reads it at start only (``ros2 param set`` then says so).
``length``
    The required length of a list.
``allow_zero``
    With a ``range`` not containing 0, also accept 0 (the "off" or "default" value).
``note``
    Advice shown with the constraints, e.g. which service changes a read-only value.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import yaml

from whisker_common.package_files import config_file, load_defaults

__all__ = ['ParameterError', 'ParameterRule', 'load_rules', 'validate_values']

RULES_FILE = 'parameters.yaml'
_RULE_KEYS = frozenset({'description', 'unit', 'range', 'choices', 'read_only', 'length', 'allow_zero', 'note'})


class ParameterError(ValueError):
    """A parameter value is not allowed; the message names the node, parameter, value and rule."""


def _kind(value: Any) -> str:
    """The value kind of a default: bool, int, float, str, or a list of one of them."""
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'int'
    if isinstance(value, float):
        return 'float'
    if isinstance(value, str):
        return 'str'
    if isinstance(value, list) and value:
        inner = {_kind(v) for v in value}
        if inner == {'int', 'float'}:
            inner = {'float'}
        if len(inner) == 1 and not inner & {'list'}:
            return f'list[{inner.pop()}]'
    raise TypeError(f'unsupported default {value!r} (need bool, int, float, str or a non-empty list of one)')


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f'{value:g}'
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, list):
        return '[' + ', '.join(_format(v) for v in value) + ']'
    return str(value)


@dataclass(frozen=True)
class ParameterRule:
    """One parameter of one node: its default, meaning and allowed values."""

    node: str
    name: str
    default: Any
    description: str
    unit: str = ''
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    length: int | None = None
    allow_zero: bool = False
    note: str = ''
    kind: str = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'kind', _kind(self.default))
        problem = self.check(self.default)
        if problem is not None:
            raise ValueError(f'{self.node}: the default of {self.name!r} breaks its own rule: {problem}')

    @property
    def element_kind(self) -> str:
        """The kind of a scalar, or of a list's elements."""
        return self.kind[5:-1] if self.kind.startswith('list[') else self.kind

    def allowed(self) -> str:
        """What values are allowed, in words (used in error messages and descriptors)."""
        kind = self.element_kind
        noun = {'bool': 'true or false', 'int': 'an integer', 'float': 'a finite number', 'str': 'a string'}[kind]
        if self.choices:
            noun = 'one of ' + ', '.join(self.choices)
        elif self.low is not None or self.high is not None:
            bound: Callable[[float], str] = (lambda v: str(int(v))) if kind == 'int' else _format
            low = '-inf' if self.low is None else bound(self.low)
            high = 'inf' if self.high is None else bound(self.high)
            noun += f' in [{low}, {high}]'
            if self.allow_zero:
                noun += ' or 0'
        if self.unit:
            noun += f' [{self.unit}]'
        if self.kind.startswith('list['):
            count = f'{self.length} ' if self.length is not None else ''
            noun = f'a list of {count}values, each {noun}'
        return noun

    def coerce(self, value: Any) -> Any:
        """``value`` in the parameter's own type where that loses nothing (an integer for a float)."""
        if self.element_kind != 'float':
            return value
        if self.kind == 'float' and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if (
            self.kind == 'list[float]'
            and isinstance(value, (list, tuple))
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        ):
            return [float(v) for v in value]
        return value

    def check(self, value: Any) -> str | None:
        """None if ``value`` (already coerced) is allowed, else why not (one line)."""
        if self.kind.startswith('list['):
            if not isinstance(value, (list, tuple)):
                return f'must be {self.allowed()}'
            if self.length is not None and len(value) != self.length:
                return f'must be {self.allowed()} (got {len(value)} values)'
            for item in value:
                problem = self._check_scalar(item)
                if problem is not None:
                    return f'must be {self.allowed()} ({_format(item)} is not)'
            return None
        problem = self._check_scalar(value)
        return None if problem is None else f'must be {self.allowed()}'

    def _check_scalar(self, value: Any) -> str | None:
        kind = self.element_kind
        if kind == 'bool':
            return None if isinstance(value, bool) else 'type'
        if kind == 'str':
            if not isinstance(value, str):
                return 'type'
            return None if not self.choices or value in self.choices else 'choice'
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return 'type'
        if kind == 'int' and not isinstance(value, int):
            return 'type'
        if not math.isfinite(value):
            return 'finite'
        if self.allow_zero and value == 0:
            return None
        if self.low is not None and value < self.low:
            return 'range'
        if self.high is not None and value > self.high:
            return 'range'
        return None

    def validate(self, value: Any) -> Any:
        """``value`` coerced to the parameter's type; :class:`ParameterError` (one line) if not allowed."""
        coerced = self.coerce(value)
        problem = self.check(coerced)
        if problem is not None:
            raise ParameterError(f"{self.node}: parameter '{self.name}' = {_format(value)} is not allowed: {problem}")
        return coerced

    def describe(self) -> str:
        """The description with its unit, as ``ros2 param describe`` shows it."""
        return f'{self.description} [{self.unit}]' if self.unit else self.description


def _rule(node: str, name: str, default: Any, spec: Mapping[str, Any], source: str) -> ParameterRule:
    unknown = set(spec) - _RULE_KEYS
    if unknown:
        raise ValueError(
            f'{source}: {node}.{name}: unknown rule keys {sorted(unknown)} (allowed: {sorted(_RULE_KEYS)})'
        )
    if 'description' not in spec:
        raise ValueError(f'{source}: {node}.{name}: a rule needs a description')
    low = high = None
    if 'range' in spec:
        low, high = (None if v is None else float(v) for v in spec['range'])
    return ParameterRule(
        node=node,
        name=name,
        default=default,
        description=str(spec['description']).strip(),
        unit=str(spec.get('unit', '')),
        low=low,
        high=high,
        choices=tuple(spec.get('choices', ())),
        read_only=bool(spec.get('read_only', False)),
        length=spec.get('length'),
        allow_zero=bool(spec.get('allow_zero', False)),
        note=str(spec.get('note', '')).strip(),
    )


def load_rules(package: str, node_key: str) -> dict[str, ParameterRule]:
    """The rules of every parameter of ``node_key``, joined with its defaults.

    Raises ValueError naming the file when a default has no rule, a rule no default, or a default
    breaks its rule.
    """
    defaults = load_defaults(package, node_key)
    path = config_file(package, RULES_FILE)
    with path.open() as stream:
        data = yaml.safe_load(stream) or {}
    specs = data.get(node_key)
    if not isinstance(specs, dict):
        raise ValueError(f'{path}: no "{node_key}:" section')
    missing = sorted(set(defaults) - set(specs))
    extra = sorted(set(specs) - set(defaults))
    if missing or extra:
        raise ValueError(f'{path}: {node_key}: parameters without a rule {missing}, rules without a default {extra}')
    return {name: _rule(node_key, name, defaults[name], specs[name], str(path)) for name in defaults}


def validate_values(rules: Mapping[str, ParameterRule], values: Mapping[str, Any]) -> dict[str, Any]:
    """Every rule's value from ``values`` (its default where absent), coerced and checked.

    Raises :class:`ParameterError` for the first value not allowed, or for a name without a rule.
    """
    unknown = sorted(set(values) - set(rules))
    if unknown:
        node = next(iter(rules.values())).node if rules else '?'
        raise ParameterError(f'{node}: unknown parameter(s) {unknown}; known: {sorted(rules)}')
    return {name: rule.validate(values[name]) if name in values else rule.default for name, rule in rules.items()}


def rules_table(rules: Sequence[ParameterRule]) -> str:
    """A Markdown table of rules (name, default, allowed, description) for package READMEs."""
    lines = ['| parameter | default | allowed | run time | description |', '|---|---|---|---|---|']
    for r in rules:
        when = 'start only' if r.read_only else 'settable'
        lines.append(f'| `{r.name}` | `{_format(r.default)}` | {r.allowed()} | {when} | {r.description} |')
    return '\n'.join(lines)
