"""Speed- and acceleration-limited point tracker: the Cartesian arm carrying the G1 head.

The arm is kinematic (its servo loop is far stiffer than anything the whiskers exert), so it
is modelled as a point that moves toward its target along the straight line at no more than
the commanded speed and accelerates and brakes at no more than the acceleration limit: a
trapezoidal (or triangular) speed profile for a standing start, re-planned smoothly from the
current velocity whenever a new target arrives mid-move.

The simulator asks for a whole batch of sample periods at once (:meth:`advance`): the
recursion runs on plain floats (a 3-vector in numpy costs more per operation than the
arithmetic), and a tracker at rest on its target costs nothing at all.
"""

from __future__ import annotations

import math

import numpy as np

_ARRIVED = 1e-12  # [m] closer than this to the target counts as there


class LimitedAccelerationTracker:
    """Track a 3-D target with bounded speed and acceleration, stepped at a fixed period.

    ``position``, ``velocity`` and ``target`` are (3,) arrays (read them freely; assign
    through :meth:`set_target` or by replacing ``position`` / ``velocity`` as a whole).
    """

    def __init__(self, position: np.ndarray, *, max_acceleration: float) -> None:
        if not max_acceleration > 0:
            raise ValueError(f'max_acceleration must be > 0, got {max_acceleration}')
        self.position = np.array(position, dtype=float)
        self.velocity = np.zeros_like(self.position)
        self.target = self.position.copy()
        self.speed = 0.0
        self.max_acceleration = float(max_acceleration)

    @property
    def moving(self) -> bool:
        """Whether a step would change the position (not at rest on the target)."""
        p, v, t = self.position, self.velocity, self.target
        return not (v[0] == 0.0 and v[1] == 0.0 and v[2] == 0.0 and p[0] == t[0] and p[1] == t[1] and p[2] == t[2])

    def set_target(self, target: np.ndarray, speed: float) -> None:
        """Head for ``target`` at up to ``speed`` [m/s]."""
        self.target = np.array(target, dtype=float)
        self.speed = float(speed)

    def step(self, dt: float) -> None:
        """Advance by ``dt``: velocity toward the speed the remaining distance allows, limited."""
        self.advance(1, dt)

    def advance(self, n: int, dt: float) -> np.ndarray:
        """Take ``n`` steps of ``dt``; return the position after each, shape (n, 3).

        Per step: the desired velocity points at the target with the speed the remaining
        distance still allows (discrete-time braking at ``max_acceleration``, capped at
        ``speed``); the velocity moves toward it by at most ``max_acceleration * dt``; a
        tracker that would arrive within the period at no more than one acceleration step of
        speed lands on the target and stops.
        """
        out = np.empty((n, 3))
        if n <= 0:
            return out
        if not self.moving:
            out[:] = self.position
            return out
        tx, ty, tz = (float(c) for c in self.target)
        px, py, pz = (float(c) for c in self.position)
        vx, vy, vz = (float(c) for c in self.velocity)
        accel = self.max_acceleration
        accel_step = accel * dt
        land_speed = accel_step * (1.0 + 1e-6)
        brake_denominator = accel_step * dt
        cruise = self.speed
        rows = []
        landed = False
        for _ in range(n):
            ox, oy, oz = tx - px, ty - py, tz - pz
            distance = math.sqrt(ox * ox + oy * oy + oz * oz)
            if distance <= _ARRIVED:
                dx = dy = dz = 0.0
            else:
                # Fastest speed from which we can still stop at the target (discrete-time braking).
                brake = accel_step * (math.sqrt(0.25 + 2.0 * distance / brake_denominator) - 0.5)
                scale = min(cruise, brake) / distance
                dx, dy, dz = ox * scale, oy * scale, oz * scale
            cx, cy, cz = dx - vx, dy - vy, dz - vz
            norm = math.sqrt(cx * cx + cy * cy + cz * cz)
            if norm > accel_step:
                limit = accel_step / norm
                cx, cy, cz = cx * limit, cy * limit, cz * limit
            vx, vy, vz = vx + cx, vy + cy, vz + cz
            speed = math.sqrt(vx * vx + vy * vy + vz * vz)
            if distance <= _ARRIVED or (speed <= land_speed and speed * dt >= distance - _ARRIVED):
                # Arrives within this period at no more than one acceleration step of speed: land.
                landed = True
                break
            px, py, pz = px + vx * dt, py + vy * dt, pz + vz * dt
            rows.append((px, py, pz))
        k = len(rows)
        if k:
            out[:k] = rows
        if landed:
            out[k:] = self.target
            self.position = self.target.copy()
            self.velocity = np.zeros(3)
        else:
            self.position = np.array((px, py, pz))
            self.velocity = np.array((vx, vy, vz))
        return out
