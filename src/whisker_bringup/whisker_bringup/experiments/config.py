"""Experiment configuration files: ``config/experiments/<experiment>.yaml``.

Layout::

    experiment: lepora2012
    defaults:            # every parameter, with its default (the full experiment)
      seed: 0
      sweep: {length: 0.1, ...}
    variants:
      full: {}           # overrides of ``defaults`` per variant (nested mappings merge)
      quick: {sweep: {speed: 0.002}}

A variant may only override keys that exist in ``defaults`` (a misspelt key is an error that
names the file and the key), and a value keeps the kind of its default (mapping or not).
"""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import Any, cast

import yaml

from whisker_common.package_files import config_file

PACKAGE = 'whisker_bringup'


class ConfigError(ValueError):
    """An experiment configuration that cannot be used; the message names the file and key."""


def default_config_path(experiment: str) -> Path:
    return config_file(PACKAGE, f'experiments/{experiment}.yaml')


def merge(base: dict[str, Any], override: dict[str, Any], *, source: str, prefix: str = '') -> dict[str, Any]:
    """``base`` with ``override`` merged in (recursively); unknown keys raise ConfigError."""
    out = copy.deepcopy(base)
    for key, value in (override or {}).items():
        where = f'{prefix}{key}'
        if key not in base:
            raise ConfigError(f'{source}: unknown key {where!r} (known: {sorted(base)})')
        if isinstance(base[key], dict):
            if not isinstance(value, dict):
                raise ConfigError(f'{source}: {where!r} must be a mapping, got {value!r}')
            out[key] = merge(base[key], value, source=source, prefix=where + '.')
        elif isinstance(value, dict):
            raise ConfigError(f'{source}: {where!r} must not be a mapping, got {value!r}')
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_experiment_config(
    experiment: str,
    variant: str,
    *,
    path: str | os.PathLike[str] | None = None,
    overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The effective configuration of ``experiment``'s ``variant`` (with ``overrides`` on top).

    The result also holds ``experiment`` and ``variant``.
    """
    path = Path(path) if path is not None else default_config_path(experiment)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f'{path}: cannot read experiment configuration ({exc})') from exc
    if not isinstance(data, dict) or not isinstance(data.get('defaults'), dict):
        raise ConfigError(f'{path}: expected a mapping with a "defaults" mapping')
    if data.get('experiment') != experiment:
        raise ConfigError(f'{path}: "experiment" is {data.get("experiment")!r}, expected {experiment!r}')
    variants = data.get('variants') or {}
    if variant not in variants:
        raise ConfigError(f'{path}: no variant {variant!r} (variants: {sorted(variants)})')
    config = merge(data['defaults'], variants[variant] or {}, source=f'{path} (variant {variant})', prefix='')
    config = merge(config, overrides or {}, source='command-line overrides')
    config['experiment'] = experiment
    config['variant'] = variant
    return config


def require(config: dict[str, Any], dotted: str, kind: type | tuple[type, ...], *, positive: bool = False) -> Any:
    """``config['a']['b']`` for ``'a.b'``, checked for type (and > 0); ConfigError names the key."""
    value: Any = config
    for part in dotted.split('.'):
        if not isinstance(value, dict) or part not in value:
            raise ConfigError(f'experiment configuration lacks {dotted!r}')
        value = value[part]
    if isinstance(value, bool) and kind in (int, float, (int, float)):
        raise ConfigError(f'experiment configuration {dotted!r} must be a number, got {value!r}')
    if not isinstance(value, kind):
        raise ConfigError(f'experiment configuration {dotted!r} has the wrong type: {value!r}')
    if positive and not cast(float, value) > 0:  # positive is asked only of numeric kinds
        raise ConfigError(f'experiment configuration {dotted!r} must be > 0, got {value!r}')
    return value
