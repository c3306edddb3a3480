"""Load and validate ``robot.yaml``, the physical description of the simulated robots.

The file is the single source of the whisker, Hall sensor, head, arm, stage and object
parameters; every generated model is built from it. Validation happens once, at load, so a
typo fails early with the file and the dotted key in the message instead of deep in MuJoCo.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any, NoReturn

import yaml

from whisker_common.package_files import config_file

PACKAGE = 'whisker_sim'
DEFAULT_FILE = 'robot.yaml'
RIGS = ('g1', 'stage')


class ConfigError(ValueError):
    """A robot configuration value is missing or wrong; the message names file and key."""


def default_config_path() -> Path:
    """Return the installed (or source-tree) ``config/robot.yaml`` of whisker_sim."""
    return config_file(PACKAGE, DEFAULT_FILE)


def load_robot_config(path: str | Path | None = None) -> dict[str, Any]:
    """Read ``path`` (default: the package's robot.yaml), validate it and return the dict.

    Raises FileNotFoundError naming the path if it does not exist, and ConfigError (a
    ValueError) naming the file and the dotted key of the first invalid value.
    """
    path = default_config_path() if path is None else Path(path)
    if not path.is_file():
        raise FileNotFoundError(f'robot config file not found: {path}')
    with path.open() as stream:
        try:
            data: dict[str, Any] = yaml.safe_load(stream)
        except yaml.YAMLError as exc:
            raise ConfigError(f'{path}: not valid YAML: {exc}') from exc
    validate_robot_config(data, source=str(path))
    data['_source'] = str(path)
    return data


def validate_robot_config(data: Any, *, source: str = '<config>') -> None:
    """Check the structure and the values of a robot configuration dict (see robot.yaml)."""
    v = _Validator(data, source)
    sim = 'simulation'
    v.positive(f'{sim}.timestep')
    v.positive(f'{sim}.sample_period')
    ratio = v.get(f'{sim}.sample_period') / v.get(f'{sim}.timestep')
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        v.fail(f'{sim}.timestep', 'must divide simulation.sample_period into a whole number of steps')
    v.choice(f'{sim}.integrator', ('euler', 'implicit', 'implicitfast', 'rk4', 'discrete'))
    v.choice(f'{sim}.cone', ('pyramidal', 'elliptic'))
    v.integer(f'{sim}.segments', minimum=2)
    v.vector(f'{sim}.gravity', 3)
    v.number(f'{sim}.min_beta_timesteps', minimum=0.5)
    v.positive(f'{sim}.min_inertia')
    v.nonnegative(f'{sim}.settle_time')
    for key in ('sleep_tolerance', 'rest_speed', 'rest_acceleration'):
        v.positive(f'{sim}.fast_forward.{key}')
    v.integer(f'{sim}.fast_forward.check_samples', minimum=1)
    v.nonnegative(f'{sim}.contact.friction')
    v.vector(f'{sim}.contact.solref', 2)
    if v.get(f'{sim}.contact.solref')[0] < 2 * v.get(f'{sim}.timestep'):
        v.fail(f'{sim}.contact.solref', 'time constant must be at least 2 timesteps')
    v.vector(f'{sim}.contact.solimp', 3)
    v.nonnegative(f'{sim}.contact.margin')

    for rig in ('g1_rig', 'stage_rig'):
        w = f'{rig}.whisker'
        v.positive(f'{w}.base_radius')
        v.positive(f'{w}.tip_radius')
        if v.get(f'{w}.tip_radius') > v.get(f'{w}.base_radius'):
            v.fail(f'{w}.tip_radius', 'must not exceed base_radius')
        v.positive(f'{w}.youngs_modulus')
        v.positive(f'{w}.density')
        v.number(f'{w}.damping_ratio', minimum=0.0, maximum=1.0)
        v.positive(f'{rig}.follicle.stiffness')
        v.boolean(f'{rig}.follicle.rigid')
        h = f'{rig}.hall'
        v.vector(f'{h}.gain', 2)
        v.vector(f'{h}.offset', 2)
        v.matrix(f'{h}.coupling', 2, 2)
        v.nonnegative(f'{h}.noise_std')
        v.positive(f'{h}.quantisation')
        rails = v.vector(f'{h}.rails', 2)
        if rails[0] >= rails[1]:
            v.fail(f'{h}.rails', 'must be [low, high] with low < high')

    g = 'g1_rig'
    lengths = v.vector(f'{g}.whisker.lengths', None, positive=True)
    tips = v.vector(f'{g}.head.tip_radial_distances', len(lengths), positive=True)
    del tips
    for key in ('bottom_radius', 'top_radius', 'height', 'tip_plane_depth', 'module_mass'):
        v.positive(f'{g}.head.{key}')
    v.integer(f'{g}.head.max_rows', minimum=1)
    v.vector(f'{g}.head.home', 3)
    v.positive(f'{g}.whisking.kp')
    v.nonnegative(f'{g}.whisking.drive_inertia')
    v.positive(f'{g}.whisking.damping_ratio')
    v.positive(f'{g}.whisking.max_speed')
    v.positive(f'{g}.whisking.max_acceleration')
    angle_range = v.vector(f'{g}.whisking.angle_range', 2)
    if angle_range[0] >= angle_range[1]:
        v.fail(f'{g}.whisking.angle_range', 'must be [low, high] with low < high')
    lo = v.vector(f'{g}.arm.workspace_min', 3)
    hi = v.vector(f'{g}.arm.workspace_max', 3)
    if any(a >= b for a, b in zip(lo, hi)):
        v.fail(f'{g}.arm.workspace_max', 'must exceed workspace_min on every axis')
    if any(not a <= p <= b for a, p, b in zip(lo, v.get(f'{g}.head.home'), hi)):
        v.fail(f'{g}.head.home', 'must lie inside the arm workspace')
    v.positive(f'{g}.arm.max_speed')
    v.positive(f'{g}.arm.max_acceleration')
    v.vector(f'{g}.objects.diameters', None, positive=True)
    top = v.positive(f'{g}.objects.top_height')
    if max(v.get(f'{g}.objects.diameters')) > top:
        v.fail(f'{g}.objects.top_height', 'must be at least the largest diameter (base under the axis)')
    v.positive(f'{g}.objects.length')
    v.vector(f'{g}.objects.position', 2)
    names = object_names(data, 'g1')
    if v.get(f'{g}.objects.default') not in names:
        v.fail(f'{g}.objects.default', f'must be one of {names}')

    s = 'stage_rig'
    v.positive(f'{s}.whisker.length')
    v.vector(f'{s}.follicle.position', 3)
    v.positive(f'{s}.pole.radius')
    v.positive(f'{s}.pole.height')
    st = f'{s}.stage'
    for axis in ('range_x', 'range_y'):
        r = v.vector(f'{st}.{axis}', 2)
        if r[0] >= r[1]:
            v.fail(f'{st}.{axis}', 'must be [low, high] with low < high')
    for key in (
        'max_speed',
        'max_acceleration',
        'repeatability',
        'carriage_mass',
        'servo_frequency',
        'extrapolation_horizon',
    ):
        v.positive(f'{st}.{key}')
    home = v.vector(f'{st}.home', 2)
    rx, ry = v.get(f'{st}.range_x'), v.get(f'{st}.range_y')
    if not (rx[0] <= home[0] <= rx[1] and ry[0] <= home[1] <= ry[1]):
        v.fail(f'{st}.home', 'must lie inside range_x x range_y')
    if v.get(f'{s}.default_object') not in object_names(data, 'stage'):
        v.fail(f'{s}.default_object', f'must be one of {object_names(data, "stage")}')


def object_names(config: dict[str, Any], rig: str) -> list[str]:
    """Names of the objects of ``rig``: the hemi-cylinders (G1) or the pole (stage), then 'none'."""
    if rig == 'g1':
        return [hemicylinder_name(d) for d in config['g1_rig']['objects']['diameters']] + ['none']
    if rig == 'stage':
        return ['pole', 'none']
    raise ValueError(f'unknown rig {rig!r}: expected one of {RIGS}')


def hemicylinder_name(diameter: float) -> str:
    """'hemicylinder_<diameter in mm>', e.g. 0.05 -> 'hemicylinder_50'."""
    return f'hemicylinder_{round(diameter * 1000):d}'


def with_overrides(config: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """Return a validated deep copy of ``config`` with dotted-key overrides applied.

    ``with_overrides(cfg, {'stage_rig.whisker.tip_radius': 0.001})`` is how variants (for
    example a uniform beam) are made without copying the file.
    """
    out = copy.deepcopy(config)
    for dotted, value in overrides.items():
        node = out
        keys = dotted.split('.')
        for key in keys[:-1]:
            if not isinstance(node.get(key), dict):
                raise ConfigError(f'override {dotted!r}: no section {key!r}')
            node = node[key]
        if keys[-1] not in node:
            raise ConfigError(f'override {dotted!r}: unknown key {keys[-1]!r}')
        node[keys[-1]] = value
    validate_robot_config(out, source=f'{config.get("_source", "<config>")} (with overrides)')
    return out


class _Validator:
    """Dotted-key access with checks; every failure names the source and the key."""

    def __init__(self, data: Any, source: str) -> None:
        if not isinstance(data, dict):
            raise ConfigError(f'{source}: the top level must be a mapping')
        self.data = data
        self.source = source

    def fail(self, key: str, problem: str) -> NoReturn:
        raise ConfigError(f'{self.source}: {key}: {problem}')

    def get(self, key: str) -> Any:
        node: Any = self.data
        for part in key.split('.'):
            if not isinstance(node, dict) or part not in node:
                self.fail(key, 'missing')
            node = node[part]
        return node

    def number(self, key: str, *, minimum: float | None = None, maximum: float | None = None) -> float:
        value = self.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(key, f'must be a finite number, got {value!r}')
        if minimum is not None and value < minimum:
            self.fail(key, f'must be >= {minimum}, got {value!r}')
        if maximum is not None and value > maximum:
            self.fail(key, f'must be <= {maximum}, got {value!r}')
        return float(value)

    def positive(self, key: str) -> float:
        value = self.number(key)
        if value <= 0:
            self.fail(key, f'must be > 0, got {value!r}')
        return value

    def nonnegative(self, key: str) -> float:
        return self.number(key, minimum=0.0)

    def integer(self, key: str, *, minimum: int) -> int:
        value = self.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            self.fail(key, f'must be an integer >= {minimum}, got {value!r}')
        return value

    def boolean(self, key: str) -> bool:
        value = self.get(key)
        if not isinstance(value, bool):
            self.fail(key, f'must be true or false, got {value!r}')
        return value

    def choice(self, key: str, options: tuple[str, ...]) -> str:
        value: str = self.get(key)
        if value not in options:
            self.fail(key, f'must be one of {options}, got {value!r}')
        return value

    def vector(self, key: str, length: int | None, *, positive: bool = False) -> list[float]:
        value = self.get(key)
        if not isinstance(value, list) or (length is not None and len(value) != length) or not value:
            self.fail(key, f'must be a list of {length or "one or more"} numbers, got {value!r}')
        for item in value:
            if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
                self.fail(key, f'must contain finite numbers only, got {value!r}')
            if positive and item <= 0:
                self.fail(key, f'must contain positive numbers only, got {value!r}')
        return [float(item) for item in value]

    def matrix(self, key: str, rows: int, cols: int) -> list[list[float]]:
        value: list[list[float]] = self.get(key)
        ok = (
            isinstance(value, list)
            and len(value) == rows
            and all(
                isinstance(row, list)
                and len(row) == cols
                and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in row)
                for row in value
            )
        )
        if not ok:
            self.fail(key, f'must be a {rows}x{cols} list of numbers, got {value!r}')
        return value
