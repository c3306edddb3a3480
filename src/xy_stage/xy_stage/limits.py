"""Limits of the XY positioning robot and goal validation (ROS-free).

The limits (travel range, top speed, acceleration, repeatability) are a property of the robot,
so they live in one place: the stage-rig section of the simulator's ``robot.yaml``
(``whisker_sim.config.load_robot_config()``). This module reads them from there and checks
goals against them; the controller and the trial protocol both use it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


class GoalRejected(ValueError):
    """A goal the stage cannot execute; ``str(exc)`` is the reason given to the client."""


@dataclass(frozen=True)
class StageLimits:
    """Travel range [m] per axis (table frame), speed [m/s], acceleration [m/s^2], repeatability [m]."""

    x_range: tuple[float, float]
    y_range: tuple[float, float]
    max_speed: float
    max_accel: float
    repeatability: float

    def __post_init__(self) -> None:
        for name in ('x_range', 'y_range'):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f'stage {name} must be finite with min < max, got {(lo, hi)}')
        for name in ('max_speed', 'max_accel', 'repeatability'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'stage {name} must be finite and > 0, got {value!r}')

    def target_reason(self, x: float, y: float) -> str | None:
        """Why ``(x, y)`` is not a valid target, or None."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return f'target ({x}, {y}) is not finite'
        tol = 1e-9
        for name, value, (lo, hi) in (('x', x, self.x_range), ('y', y, self.y_range)):
            if value < lo - tol or value > hi + tol:
                return (
                    f'target {name} = {value * 1e3:.3f} mm is outside the stage range '
                    f'[{lo * 1e3:.1f}, {hi * 1e3:.1f}] mm'
                )
        return None

    def speed_reason(self, speed: float) -> str | None:
        """Why ``speed`` is not a valid cruise speed, or None."""
        if not math.isfinite(speed):
            return f'speed {speed} is not finite'
        if speed <= 0.0:
            return f'speed {speed * 1e3:.3f} mm/s must be > 0'
        if speed > self.max_speed * (1.0 + 1e-9):
            return f'speed {speed * 1e3:.3f} mm/s exceeds the stage limit {self.max_speed * 1e3:.1f} mm/s'
        return None

    def check_goal(self, x: float, y: float, speed: float) -> None:
        """Raise :class:`GoalRejected` with the reason if the goal is invalid."""
        reason = self.target_reason(x, y) or self.speed_reason(speed)
        if reason is not None:
            raise GoalRejected(reason)

    def clip(self, x: float, y: float) -> tuple[float, float]:
        """The nearest point of the travel range to ``(x, y)``."""
        return (min(max(x, self.x_range[0]), self.x_range[1]), min(max(y, self.y_range[0]), self.y_range[1]))

    def contains(self, x: float, y: float) -> bool:
        return self.target_reason(x, y) is None

    @classmethod
    def from_mapping(cls, section: Mapping[str, Any], *, source: str = 'stage limits') -> StageLimits:
        """Build from a mapping with ``range_x``, ``range_y`` ([min, max] m), ``max_speed``,
        ``max_acceleration`` and ``repeatability`` (the keys of robot.yaml's ``stage_rig.stage``);
        errors name ``source`` and the key."""

        def get(key: str) -> Any:
            if key not in section:
                raise KeyError(f'{source}: missing key {key!r} (have {sorted(section)})')
            return section[key]

        def pair(key: str) -> tuple[float, float]:
            value = get(key)
            if not (isinstance(value, (list, tuple)) and len(value) == 2):
                raise ValueError(f'{source}: {key!r} must be [min, max] in m, got {value!r}')
            return float(value[0]), float(value[1])

        try:
            return cls(
                pair('range_x'),
                pair('range_y'),
                float(get('max_speed')),
                float(get('max_acceleration')),
                float(get('repeatability')),
            )
        except (TypeError, ValueError) as exc:
            raise ValueError(f'{source}: {exc}') from exc


def load_stage_limits(config: Mapping[str, Any] | None = None) -> StageLimits:
    """Read the stage limits from the robot configuration (default: whisker_sim's ``robot.yaml``).

    Raises KeyError naming the file and the missing key when the stage-rig section lacks one.
    """
    source = 'robot config'
    if config is None:
        from whisker_sim.config import load_robot_config

        config = load_robot_config()
        source = 'whisker_sim/config/robot.yaml'
    section = stage_section(config, source=source)
    return StageLimits.from_mapping(section, source=f'{source} [{STAGE_SECTION_PATH}]')


STAGE_SECTION_PATH = 'stage_rig.stage'


def stage_section(config: Mapping[str, Any], *, source: str = 'robot config') -> Mapping[str, Any]:
    """The stage-limits section of the robot configuration."""
    node: Any = config
    for key in STAGE_SECTION_PATH.split('.'):
        if not isinstance(node, Mapping) or key not in node:
            raise KeyError(f'{source}: no section {STAGE_SECTION_PATH!r} with the XY-stage limits')
        node = node[key]
    section: Mapping[str, Any] = node
    return section
