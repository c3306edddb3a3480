"""Tri-axis Hall-effect sensor of the whisker follicle: base deflection angles -> volts.

The magnet on the whisker base turns with the follicle; the sensor IC is programmed to give
two voltages, one per bending axis. Model, per whisker and sample::

    v = clip(q * round((offset + gain * (C @ theta) + noise) / q), rail_low, rail_high)

with ``theta = (theta_x, theta_y)`` the base deflection [rad], ``gain`` per output axis
[V/rad], ``C`` the 2x2 cross-axis coupling matrix (row = output axis; identity = none),
``noise`` Gaussian with standard deviation ``noise_std`` [V], ``q`` the ADC step (1 mV: the
resolution the analysis bins at). Noise comes from a seeded ``numpy.random.Generator``, so a
run is reproducible from its seed. Everything is vectorised over samples and whiskers.

``gain`` and ``offset`` may be (2,) (every whisker alike) or (W, 2), ``coupling`` (2, 2) or
(W, 2, 2): a robot whose modules differ (``whisker_sim.variability``). ``extra_noise`` (an
object with ``sample(n) -> (n, W, 2)``, e.g. ``variability.SensorNoise``) adds 1/f noise and
offset drift before quantisation; the white noise stream is the same with or without it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from whisker_sim.config import HallConfig


class HallSensorModel:
    """Convert base deflections of shape (..., 2) to quantised, saturated Hall voltages."""

    def __init__(
        self,
        *,
        gain: Any,
        offset: Any,
        coupling: Any,
        noise_std: float,
        quantisation: float,
        rails: Any,
        seed: int | None = 0,
        extra_noise: Any = None,
    ) -> None:
        self.gain = np.asarray(gain, dtype=float)
        self.offset = np.asarray(offset, dtype=float)
        self.coupling = np.asarray(coupling, dtype=float)
        if self.gain.shape[-1:] != (2,) or self.offset.shape[-1:] != (2,) or self.coupling.shape[-2:] != (2, 2):
            raise ValueError(
                'gain and offset must be (2,) or (W, 2), coupling (2, 2) or (W, 2, 2); got '
                f'{self.gain.shape}, {self.offset.shape}, {self.coupling.shape}'
            )
        self.extra_noise = extra_noise
        self.noise_std = float(noise_std)
        self.quantisation = float(quantisation)
        self.rails = (float(rails[0]), float(rails[1]))
        if self.quantisation <= 0:
            raise ValueError(f'quantisation must be > 0, got {quantisation}')
        if self.noise_std < 0:
            raise ValueError(f'noise_std must be >= 0, got {noise_std}')
        if self.rails[0] >= self.rails[1]:
            raise ValueError(f'rails must be (low, high) with low < high, got {rails}')
        # Combined linear map: volts = offset + theta @ transfer.T (per whisker where they differ)
        self._transfer = self.gain[..., :, None] * self.coupling
        self._per_whisker = self._transfer.ndim == 3
        self.rng = np.random.default_rng(seed)

    @classmethod
    def from_config(cls, hall: HallConfig, *, seed: int | None = 0) -> HallSensorModel:
        """Build from the ``<rig>.hall`` section of the robot config."""
        return cls(
            gain=hall.gain,
            offset=hall.offset,
            coupling=hall.coupling,
            noise_std=hall.noise_std,
            quantisation=hall.quantisation,
            rails=hall.rails,
            seed=seed,
        )

    def reseed(self, seed: int | None) -> None:
        """Restart the noise stream from ``seed``."""
        self.rng = np.random.default_rng(seed)

    def ideal(self, deflection: np.ndarray) -> np.ndarray:
        """Noise-free, unquantised, unclipped output ``offset + gain * C @ theta`` [V]."""
        deflection = np.asarray(deflection, dtype=float)
        if self._per_whisker:
            per_whisker: np.ndarray = self.offset + np.einsum('...wj,wij->...wi', deflection, self._transfer)
            return per_whisker
        shared: np.ndarray = self.offset + deflection @ self._transfer.T
        return shared

    def __call__(self, deflection: np.ndarray) -> np.ndarray:
        """Volts for deflections of shape (..., 2) [rad]: noise, quantisation, saturation."""
        volts = self.ideal(deflection)
        if self.extra_noise is not None and volts.ndim == 3:
            volts = volts + self.extra_noise.sample(volts.shape[0])
        if self.noise_std > 0:
            volts = volts + self.rng.normal(0.0, self.noise_std, size=volts.shape)
        volts = np.round(volts / self.quantisation) * self.quantisation
        clipped: np.ndarray = np.clip(volts, self.rails[0], self.rails[1], out=volts)
        return clipped

    def deflection_of(self, volts: np.ndarray) -> np.ndarray:
        """Invert the noise-free linear map: the deflection [rad] that gives ``volts``."""
        centred = np.asarray(volts, dtype=float) - self.offset
        if self._per_whisker:
            per_whisker: np.ndarray = np.einsum('wij,...wj->...wi', np.linalg.inv(self._transfer), centred)
            return per_whisker
        shared: np.ndarray = np.linalg.solve(self._transfer, centred.T).T
        return shared
