"""Limits of the XY positioning robot and goal validation (ROS-free).

The limits (travel range, top speed, acceleration, repeatability) are a property of the robot,
so they live in one place: the stage-rig section of the simulator's ``robot.yaml``
(``whisker_sim.config.load_robot_config()``). This module reads them from there and checks
goals against them; the controller and the trial protocol both use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from whisker_sim.config import RobotConfig, StageConfig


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
    def from_config(cls, stage: StageConfig) -> StageLimits:
        """The limits of the robot config's ``stage_rig.stage`` section."""
        return cls(
            (stage.range_x[0], stage.range_x[1]),
            (stage.range_y[0], stage.range_y[1]),
            stage.max_speed,
            stage.max_acceleration,
            stage.repeatability,
        )


def load_stage_limits(config: RobotConfig | None = None) -> StageLimits:
    """The stage limits of a robot configuration (default: whisker_sim's ``robot.yaml``)."""
    if config is None:
        from whisker_sim.config import load_robot_config

        config = load_robot_config()
    return StageLimits.from_config(config.stage_rig.stage)
