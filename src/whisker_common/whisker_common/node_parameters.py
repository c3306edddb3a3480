"""Declare a node's parameters from its package's defaults and rules, and keep them valid.

:func:`declare_parameters` declares every parameter of a node with a ``ParameterDescriptor``
built from its rule (description with unit, ``FloatingPointRange`` / ``IntegerRange``, the
allowed choices, ``read_only``), so ``ros2 param describe`` shows what a value means and allows.
The same rules check the values:

* at start, before anything is declared: a value from ``-p`` or a parameters file that is not
  allowed raises :class:`~whisker_common.runtime.ConfigurationError` with one line naming the
  node, the parameter, the value and what is allowed (the runtime prints it and exits with 2);
* at run time (``ros2 param set``): a value not allowed is rejected with that reason, a
  read-only parameter says so, and the node's own ``on_set`` callback sees only allowed values.

An integer is accepted where a float is expected (``-p real_time_factor:=0``), at start and at
run time, and stored as a float.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from whisker_common.parameters import ParameterError, ParameterRule, load_rules
from whisker_common.runtime import ConfigurationError

__all__ = ['declare_parameters', 'descriptor_of']

#: A node's run-time check: the proposed parameters (name -> value, already allowed by their
#: rules) -> None to accept, or the reason to reject. It may apply them when it accepts.
OnSet = Callable[[dict[str, Any]], str | None]


def descriptor_of(rule: ParameterRule) -> ParameterDescriptor:
    """The ROS descriptor of a rule."""
    descriptor = ParameterDescriptor(
        name=rule.name, description=rule.describe(), read_only=rule.read_only, dynamic_typing=False
    )
    constraints = [f'{rule.allowed()}']
    if rule.note:
        constraints.append(rule.note)
    descriptor.additional_constraints = '; '.join(constraints)
    if rule.low is not None and rule.high is not None and not rule.allow_zero:
        if rule.element_kind == 'float':
            descriptor.floating_point_range = [FloatingPointRange(from_value=rule.low, to_value=rule.high, step=0.0)]
        elif rule.element_kind == 'int' and rule.kind == 'int':
            descriptor.integer_range = [IntegerRange(from_value=int(rule.low), to_value=int(rule.high), step=0)]
    return descriptor


def declare_parameters(node: Node, package: str, node_key: str, *, on_set: OnSet | None = None) -> dict[str, Any]:
    """Declare every parameter of ``node_key`` on ``node``; their values.

    ``node_key`` is the node's section in the package's files (its default name: a node renamed
    at start, ``-r __node:=other``, still has the same parameters).

    ``on_set`` is called at run time with the parameters being set (after their rules accepted
    them); it returns None to accept or a reason to reject. Raises ConfigurationError (one line)
    when a start value is not allowed or the rules file does not match the defaults.
    """
    try:
        rules = load_rules(package, node_key)
    except (ValueError, KeyError, FileNotFoundError, TypeError) as exc:
        raise ConfigurationError(str(exc).strip('"')) from None
    # The overrides given at start (-p, parameters files): checked and coerced before declaring,
    # so a bad value gets one line instead of rclpy's exception, and 0 is accepted for 0.0.
    overrides = getattr(node, '_parameter_overrides', {})
    values: dict[str, Any] = {}
    for name, rule in rules.items():
        value = overrides[name].value if name in overrides else rule.default
        try:
            values[name] = rule.validate(value)
        except ParameterError as exc:
            raise ConfigurationError(str(exc)) from None
    for name, rule in rules.items():
        node.declare_parameter(name, values[name], descriptor_of(rule), ignore_override=True)

    def coerce(params: list[Parameter]) -> list[Parameter]:
        out = []
        for param in params:
            rule = rules.get(param.name)
            if rule is not None and param.type_ != Parameter.Type.NOT_SET:
                coerced = rule.coerce(param.value)
                if coerced is not param.value:
                    param = Parameter(param.name, value=coerced)
            out.append(param)
        return out

    def check(params: list[Parameter]) -> SetParametersResult:
        proposed: dict[str, Any] = {}
        for param in params:
            rule = rules.get(param.name)
            if rule is None:
                continue
            problem = rule.check(param.value)
            if problem is not None:
                return SetParametersResult(successful=False, reason=f"parameter '{param.name}' {problem}")
            proposed[param.name] = param.value
        if proposed and on_set is not None:
            try:
                reason = on_set(proposed)
            except (ValueError, TypeError) as exc:
                reason = str(exc)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_pre_set_parameters_callback(coerce)
    node.add_on_set_parameters_callback(check)
    return values
