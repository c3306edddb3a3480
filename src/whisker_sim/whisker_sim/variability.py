"""How the simulated robot varies, as a real one does: robot instance, session, trial, noise.

ROS-free and seeded. Magnitudes come from ``config/variability.yaml`` (one source; each with
its unit and where it comes from); this module draws from them:

* :class:`RobotInstance` (robot seed): per whisker module, the spread of length, diameter,
  Young's modulus, rest curvature, follicle stiffness, Hall gain, offset, cross-axis coupling
  and magnet misalignment. Fixed for the life of a robot.
* :class:`SessionDraw` (session seed): Hall gain and offset drift since the last session, a
  slow offset random walk within it, where the object was placed (x, y, height, yaw) and how
  the head (G1) or the follicle case (stage) was mounted.
* :class:`TrialDraws` (a stream seeded by the session): per whisk amplitude and phase jitter,
  per arm move the arm's repeatability error, per stage trial the stage's repeatability, its
  controller latency and duty-cycle phase, and the contact friction of each trial.
* :class:`SensorNoise`: the 1/f part of the Hall noise and the offset random walk, streamed
  batch by batch (the white part and quantisation stay in ``HallSensorModel``).

Draws of every level come from their own generator, keyed by (seed, level, rig, whisker), so
adding rows or changing one level never changes the others' draws, and the Hall white-noise
stream of the ``ideal`` profile is the one of a simulator without variability (bit for bit).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeGuard

import numpy as np
import yaml

from whisker_common.package_files import config_file

if TYPE_CHECKING:
    from whisker_sim.config import HallConfig

PACKAGE = 'whisker_sim'
DEFAULT_FILE = 'variability.yaml'
PROFILES_DEFAULT = 'realistic'
LEVELS = ('robot', 'session', 'trial', 'noise')
RIG_CODES = {'g1': 1, 'stage': 2}
MAX_WHISKERS = {'g1': 24, 'stage': 1}
_STREAMS = {'robot': 11, 'session': 12, 'trial': 13, 'noise': 14, 'whisk': 15, 'arm': 16}

# The schema: every magnitude per level, with the unit the code applies it in.
MAGNITUDES: dict[str, dict[str, str]] = {
    'robot': {
        'whisker_length': 'relative',
        'whisker_diameter': 'relative',
        'youngs_modulus': 'relative',
        'rest_curvature': '1/m',
        'follicle_stiffness': 'relative',
        'hall_gain': 'relative',
        'hall_offset': 'V',
        'hall_coupling': '1',
        'magnet_misalignment': 'rad',
    },
    'session': {
        'hall_gain_drift': 'relative',
        'hall_offset_drift': 'V',
        'hall_offset_walk': 'V/sqrt(s)',
        'object_position': 'm',
        'object_height': 'm',
        'object_yaw': 'rad',
        'head_mounting': 'm',
    },
    'trial': {
        'whisk_amplitude': 'relative',
        'whisk_phase': 's',
        'arm_repeatability': 'm',
        'stage_repeatability': 'm',
        'stage_latency': 's',
        'stage_duty_cycle_phase': 'duty cycles',
        'stage_follicle_creep': 'relative',
        'friction': 'relative',
    },
    'noise': {'pink': 'V'},
}
# Upper bounds that keep a draw physical (a 4-sigma draw must not make a whisker negative).
_MAXIMA = {'relative': 0.2, 'duty cycles': 1.0}


class VariabilityError(ValueError):
    """A variability profile or magnitude is missing or wrong; the message names file and key."""


@dataclass(frozen=True)
class Magnitude:
    """One magnitude: its value (a standard deviation unless the unit says otherwise), unit, source."""

    value: float
    unit: str
    source: str


@dataclass(frozen=True)
class VariabilityProfile:
    """A named, validated set of magnitudes and the calibration scale of each rig."""

    name: str
    magnitudes: Mapping[str, Mapping[str, Magnitude]]
    calibration: Mapping[str, float]
    pink_band: tuple[float, float]
    source: str = '<profile>'

    def value(self, level: str, key: str, rig: str) -> float:
        """The magnitude to apply on ``rig``: the configured value, times the rig's calibration
        scale where the source is ``calibrated``."""
        m = self.magnitudes[level][key]
        return m.value * self.calibration[rig] if m.source == 'calibrated' else m.value

    @property
    def is_ideal(self) -> bool:
        """True when every magnitude is zero: the robot does not vary at all."""
        return all(m.value == 0.0 for level in self.magnitudes.values() for m in level.values())

    def to_dict(self) -> dict[str, Any]:
        return {
            'name': self.name,
            'source': self.source,
            'calibration': dict(self.calibration),
            'pink_band': list(self.pink_band),
            'magnitudes': {lv: {k: asdict(m) for k, m in ms.items()} for lv, ms in self.magnitudes.items()},
        }


def default_variability_path() -> Path:
    """The installed (or source-tree) ``config/variability.yaml`` of whisker_sim."""
    return config_file(PACKAGE, DEFAULT_FILE)


def profile_names(path: str | Path | None = None) -> list[str]:
    """The profiles the file defines."""
    return sorted(_read(path)[1]['profiles'])


def load_profile(name: str = PROFILES_DEFAULT, path: str | Path | None = None) -> VariabilityProfile:
    """Read and validate profile ``name`` of ``path`` (default: the package's variability.yaml).

    VariabilityError names the file, the dotted key and what is allowed: an unknown profile,
    a missing section or magnitude, a negative, NaN or too large value, a wrong unit.
    """
    source, data = _read(path)
    profiles = data['profiles']
    if name not in profiles:
        raise VariabilityError(f'{source}: unknown variability profile {name!r}: expected one of {sorted(profiles)}')
    return parse_profile(name, profiles[name], source=source, pink_band=data.get('pink_band'))


def parse_profile(name: str, body: Any, *, source: str = '<profile>', pink_band: Any = None) -> VariabilityProfile:
    """Validate one profile's mapping (the YAML body of ``profiles.<name>``)."""
    where = f'{source}: profiles.{name}'
    if not isinstance(body, dict):
        raise VariabilityError(f'{where}: must be a mapping with sections {list(LEVELS) + ["calibration"]}')
    unknown = set(body) - set(LEVELS) - {'calibration'}
    if unknown:
        raise VariabilityError(
            f'{where}: unknown section(s) {sorted(unknown)}; allowed: {list(LEVELS)} and calibration'
        )
    magnitudes: dict[str, dict[str, Magnitude]] = {}
    for level, schema in MAGNITUDES.items():
        section = body.get(level)
        if not isinstance(section, dict):
            raise VariabilityError(f'{where}.{level}: missing section (a mapping of {sorted(schema)})')
        extra = set(section) - set(schema)
        if extra:
            raise VariabilityError(f'{where}.{level}: unknown magnitude(s) {sorted(extra)}; allowed: {sorted(schema)}')
        magnitudes[level] = {}
        for key, unit in schema.items():
            if key not in section:
                raise VariabilityError(f'{where}.{level}.{key}: missing (a value in {unit})')
            magnitudes[level][key] = _magnitude(f'{where}.{level}.{key}', section[key], unit)
    calibration = body.get('calibration')
    if not isinstance(calibration, dict):
        raise VariabilityError(f'{where}.calibration: missing section ({{g1: {{scale: s}}, stage: {{scale: s}}}})')
    scales = {}
    for rig in RIG_CODES:
        entry = calibration.get(rig)
        scale = entry.get('scale') if isinstance(entry, dict) else None
        if not _finite(scale) or scale < 0:
            raise VariabilityError(f'{where}.calibration.{rig}.scale: must be a finite number >= 0, got {scale!r}')
        scales[rig] = float(scale)
    band = (0.05, 500.0) if pink_band is None else pink_band
    if (
        not isinstance(band, (list, tuple))
        or len(band) != 2
        or not all(_finite(b) for b in band)
        or not 0 < band[0] < band[1]
    ):
        raise VariabilityError(f'{source}: pink_band: must be [low, high] in Hz with 0 < low < high, got {band!r}')
    return VariabilityProfile(
        name=name, magnitudes=magnitudes, calibration=scales, pink_band=(float(band[0]), float(band[1])), source=source
    )


def _read(path: str | Path | None) -> tuple[str, dict[str, Any]]:
    """The file's source name and its parsed YAML (a copy of the cached parse).

    Parsed once per version of the file (its path, size and modification time): planning an
    experiment asks for the profile of every run, and parsing the YAML each time cost seconds.
    """
    path = default_variability_path() if path is None else Path(path)
    if not path.is_file():
        raise VariabilityError(f'variability file not found: {path}')
    stat = path.stat()
    source, data = _parse(str(path), stat.st_size, stat.st_mtime_ns)
    return source, copy.deepcopy(data)  # the cached parse stays as the file has it


@lru_cache(maxsize=8)
def _parse(path: str, size: int, mtime_ns: int) -> tuple[str, dict[str, Any]]:
    del size, mtime_ns  # the cache key: a changed file is parsed again
    try:
        data = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as exc:
        raise VariabilityError(f'{path}: not valid YAML: {exc}') from exc
    if not isinstance(data, dict) or not isinstance(data.get('profiles'), dict):
        raise VariabilityError(f'{path}: profiles: missing section (a mapping of profile names)')
    return path, data


def _finite(x: Any) -> TypeGuard[float]:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _magnitude(key: str, raw: Any, unit: str) -> Magnitude:
    if isinstance(raw, dict):
        value, given_unit, source = raw.get('value'), raw.get('unit', unit), str(raw.get('source', ''))
    else:
        value, given_unit, source = raw, unit, ''
    if str(given_unit) != unit:
        raise VariabilityError(f'{key}: unit must be {unit!r}, got {given_unit!r}')
    maximum = _MAXIMA.get(unit, math.inf)
    if not _finite(value) or value < 0 or value > maximum:
        allowed = f'0 .. {maximum}' if math.isfinite(maximum) else '>= 0'
        raise VariabilityError(f'{key}: must be a finite number {allowed} ({unit}), got {value!r}')
    if value > 0 and not source:
        raise VariabilityError(f'{key}: a non-zero magnitude needs a source (paper, datasheet, estimate or calibrated)')
    return Magnitude(float(value), unit, source)


def _rng(seed: int, stream: str, rig: str, *index: int) -> np.random.Generator:
    """A generator keyed by (seed, stream, rig, index...): independent of every other key."""
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise VariabilityError(f'seeds must be integers >= 0, got {seed!r}')
    return np.random.default_rng([int(seed), _STREAMS[stream], RIG_CODES[rig], *index])


# --------------------------------------------------------------------------------- robot
@dataclass(frozen=True)
class WhiskerDraw:
    """The manufacturing spread of one whisker module (factors multiply the nominal values)."""

    length_factor: float = 1.0
    diameter_factor: float = 1.0
    youngs_factor: float = 1.0
    rest_curvature: float = 0.0  # [1/m], in the whisker's x-z plane
    follicle_factor: float = 1.0
    hall_gain_factor: tuple[float, float] = (1.0, 1.0)
    hall_offset: tuple[float, float] = (0.0, 0.0)  # [V] added to the nominal offset
    hall_coupling: tuple[float, float] = (0.0, 0.0)  # added to the off-diagonals (xy, yx)
    magnet_angle: float = 0.0  # [rad] rotation of the magnet about the shaft


@dataclass(frozen=True)
class RobotInstance:
    """One robot: the spread of every whisker module of a rig, drawn from the robot seed."""

    rig: str
    robot_seed: int
    whiskers: tuple[WhiskerDraw, ...]

    @classmethod
    def draw(cls, profile: VariabilityProfile, rig: str, robot_seed: int) -> RobotInstance:
        """Draw the modules of ``rig`` (all 24 on the G1 head, so a row count changes nothing)."""
        v = {k: profile.value('robot', k, rig) for k in MAGNITUDES['robot']}
        whiskers = []
        for i in range(MAX_WHISKERS[rig]):
            g = _rng(robot_seed, 'robot', rig, i)
            z = g.standard_normal(11)
            whiskers.append(
                WhiskerDraw(
                    length_factor=1.0 + v['whisker_length'] * z[0],
                    diameter_factor=1.0 + v['whisker_diameter'] * z[1],
                    youngs_factor=1.0 + v['youngs_modulus'] * z[2],
                    rest_curvature=v['rest_curvature'] * z[3],
                    follicle_factor=1.0 + v['follicle_stiffness'] * z[4],
                    hall_gain_factor=(1.0 + v['hall_gain'] * z[5], 1.0 + v['hall_gain'] * z[6]),
                    hall_offset=(v['hall_offset'] * z[7], v['hall_offset'] * z[8]),
                    hall_coupling=(v['hall_coupling'] * z[9], v['hall_coupling'] * z[10]),
                    magnet_angle=v['magnet_misalignment'] * g.standard_normal(),
                )
            )
        return cls(rig=rig, robot_seed=int(robot_seed), whiskers=tuple(whiskers))


# ------------------------------------------------------------------------------- session
@dataclass(frozen=True)
class SessionDraw:
    """What differs between two recording sessions of the same robot."""

    rig: str
    session_seed: int
    hall_gain_factor: tuple[tuple[float, float], ...]  # per whisker (x, y)
    hall_offset: tuple[tuple[float, float], ...]  # [V] per whisker (x, y)
    object_offset: tuple[float, float, float]  # [m] placement error (x, y, height)
    object_yaw: float  # [rad] about the vertical
    mounting_offset: tuple[float, float, float]  # [m] head (G1) / follicle case (stage)

    @classmethod
    def draw(cls, profile: VariabilityProfile, rig: str, session_seed: int, robot_seed: int) -> SessionDraw:
        """Draw a session of robot ``robot_seed`` (sessions of two robots are independent too)."""
        v = {k: profile.value('session', k, rig) for k in MAGNITUDES['session']}
        gains, offsets = [], []
        for i in range(MAX_WHISKERS[rig]):
            z = _rng(session_seed, 'session', rig, robot_seed, i).standard_normal(4)
            gains.append((1.0 + v['hall_gain_drift'] * z[0], 1.0 + v['hall_gain_drift'] * z[1]))
            offsets.append((v['hall_offset_drift'] * z[2], v['hall_offset_drift'] * z[3]))
        z = _rng(session_seed, 'session', rig, robot_seed, 1000).standard_normal(7)
        mounting = v['head_mounting']
        return cls(
            rig=rig,
            session_seed=int(session_seed),
            hall_gain_factor=tuple(gains),
            hall_offset=tuple(offsets),
            object_offset=(v['object_position'] * z[0], v['object_position'] * z[1], v['object_height'] * z[2]),
            object_yaw=v['object_yaw'] * z[3],
            mounting_offset=(float(mounting * z[4]), float(mounting * z[5]), float(mounting * z[6])),
        )


# --------------------------------------------------------------------------------- model
@dataclass(frozen=True)
class ModelVariation:
    """What the model builder changes in the composed model: per-whisker beams, placements."""

    whiskers: tuple[WhiskerDraw, ...]
    object_offset: tuple[float, float, float]
    object_yaw: float
    mounting_offset: tuple[float, float, float]

    def whisker(self, index: int) -> WhiskerDraw:
        return self.whiskers[index]


@dataclass(frozen=True)
class StageTrialDraw:
    """The stage's part of one Evans trial: repeatability error, latency, duty-cycle phase."""

    position_error: tuple[float, float]  # [m] (x, y) added to every setpoint of the trial
    latency_delta: float  # [s] added to the controller's command latency
    duty_cycle_phase: float  # fraction of a duty cycle (0..1) the trial's first tick is late
    follicle_factor: float = 1.0  # the follicle's stiffness in this trial relative to the robot's


# -------------------------------------------------------------------------------- runtime
@dataclass
class Variability:
    """The variability of one simulated robot in one session: draws, streams, publication.

    ``Variability.create('realistic', rig='g1', robot_seed=0, session_seed=0)``;
    :meth:`new_session` switches to another session of the same robot.
    """

    profile: VariabilityProfile
    rig: str
    robot: RobotInstance
    session: SessionDraw
    _trial_rng: np.random.Generator = field(repr=False, default=None)  # type: ignore[assignment]
    _whisk_rng: np.random.Generator = field(repr=False, default=None)  # type: ignore[assignment]
    _arm_rng: np.random.Generator = field(repr=False, default=None)  # type: ignore[assignment]
    stream_key: int = 0

    @classmethod
    def create(
        cls,
        profile: VariabilityProfile | str = PROFILES_DEFAULT,
        *,
        rig: str,
        robot_seed: int = 0,
        session_seed: int = 0,
        path: str | Path | None = None,
    ) -> Variability:
        if isinstance(profile, str):
            profile = load_profile(profile, path)
        if rig not in RIG_CODES:
            raise VariabilityError(f'unknown rig {rig!r}: expected one of {sorted(RIG_CODES)}')
        robot = RobotInstance.draw(profile, rig, robot_seed)
        out = cls(
            profile=profile, rig=rig, robot=robot, session=SessionDraw.draw(profile, rig, session_seed, robot_seed)
        )
        out._start_streams()
        return out

    def _start_streams(self, key: int = 0) -> None:
        s, r = self.session.session_seed, self.robot.robot_seed
        self.stream_key = int(key)
        self._trial_rng = _rng(s, 'trial', self.rig, r, self.stream_key)
        self._whisk_rng = _rng(s, 'whisk', self.rig, r, self.stream_key)
        self._arm_rng = _rng(s, 'arm', self.rig, r, self.stream_key)

    def new_session(self, session_seed: int) -> None:
        """Another session of the same robot: fresh session draws and trial streams."""
        self.session = SessionDraw.draw(self.profile, self.rig, session_seed, self.robot.robot_seed)
        self._start_streams()

    def restart_streams(self, key: int = 0) -> None:
        """Restart the per-trial streams of this session, keyed by ``key`` (the simulator passes
        its noise seed): the same key replays a recording exactly, another key (another trial or
        sweep of the session) gets its own trial draws, whisk jitter, arm errors and 1/f noise."""
        self._start_streams(key)

    @property
    def is_ideal(self) -> bool:
        return self.profile.is_ideal

    def value(self, level: str, key: str) -> float:
        return self.profile.value(level, key, self.rig)

    # -- what the builder and the Hall model take ------------------------------------------
    def model_variation(self) -> ModelVariation | None:
        """The model changes of this robot and session (None for the ideal profile)."""
        if self.is_ideal:
            return None
        s = self.session
        return ModelVariation(
            whiskers=self.robot.whiskers,
            object_offset=s.object_offset,
            object_yaw=s.object_yaw,
            mounting_offset=s.mounting_offset,
        )

    def hall_parameters(self, hall: HallConfig, n_whiskers: int) -> dict[str, np.ndarray]:
        """Per-whisker gain (W, 2), offset (W, 2) and coupling (W, 2, 2) from a ``<rig>.hall`` section.

        gain = nominal x robot factor x session drift; offset = nominal + robot + session;
        coupling = (nominal + robot off-diagonals) rotated by the magnet's misalignment.
        """
        gain = np.empty((n_whiskers, 2))
        offset = np.empty((n_whiskers, 2))
        coupling = np.empty((n_whiskers, 2, 2))
        base_c = np.asarray(hall.coupling, dtype=float)
        for i in range(n_whiskers):
            w = self.robot.whiskers[i]
            gain[i] = (
                np.asarray(hall.gain, float)
                * np.asarray(w.hall_gain_factor)
                * np.asarray(self.session.hall_gain_factor[i])
            )
            offset[i] = (
                np.asarray(hall.offset, float) + np.asarray(w.hall_offset) + np.asarray(self.session.hall_offset[i])
            )
            c = base_c + np.array([[0.0, w.hall_coupling[0]], [w.hall_coupling[1], 0.0]])
            ca, sa = math.cos(w.magnet_angle), math.sin(w.magnet_angle)
            coupling[i] = c @ np.array([[ca, -sa], [sa, ca]])
        return {'gain': gain, 'offset': offset, 'coupling': coupling}

    def sensor_noise(self, n_whiskers: int, sample_period: float) -> SensorNoise | None:
        """The 1/f noise and offset walk of this session's current recording, keyed like the
        trial streams (None when both are zero)."""
        pink, walk = self.value('noise', 'pink'), self.value('session', 'hall_offset_walk')
        if pink == 0.0 and walk == 0.0:
            return None
        return SensorNoise(
            n_whiskers=n_whiskers,
            sample_period=sample_period,
            pink_std=pink,
            walk_std=walk,
            band=self.profile.pink_band,
            rng=_rng(self.session.session_seed, 'noise', self.rig, self.robot.robot_seed, self.stream_key),
        )

    # -- per trial / whisk / move ----------------------------------------------------------
    def friction_factor(self) -> float:
        """A new trial's contact friction factor (redrawn at each reset and stage trial)."""
        sd = self.value('trial', 'friction')
        return float(max(0.05, 1.0 + sd * self._trial_rng.standard_normal())) if sd else 1.0

    def stage_trial(self) -> StageTrialDraw:
        """The stage's draws for one trial.

        The follicle's creep is log-normal (``exp(sd * z)``): a stiffness factor stays positive
        however large the calibrated spread, and equals ``1 + sd * z`` to first order."""
        g = self._trial_rng
        rep, lat = self.value('trial', 'stage_repeatability'), self.value('trial', 'stage_latency')
        phase = self.value('trial', 'stage_duty_cycle_phase')
        creep = self.value('trial', 'stage_follicle_creep')
        z = g.standard_normal(3)
        u = g.uniform()
        follicle = math.exp(creep * g.standard_normal()) if creep else 1.0
        return StageTrialDraw(
            position_error=(rep * z[0], rep * z[1]),
            latency_delta=lat * z[2],
            duty_cycle_phase=phase * u,
            follicle_factor=follicle,
        )

    def whisk_jitter(self) -> tuple[float, float]:
        """(amplitude factor, time shift [s]) of the next whisk cycle."""
        amp, phase = self.value('trial', 'whisk_amplitude'), self.value('trial', 'whisk_phase')
        if amp == 0.0 and phase == 0.0:
            return 1.0, 0.0
        z = self._whisk_rng.standard_normal(2)
        return 1.0 + amp * z[0], phase * z[1]

    def arm_error(self) -> np.ndarray:
        """The arm's repeatability error (3,) [m] of the next move."""
        sd = self.value('trial', 'arm_repeatability')
        return sd * self._arm_rng.standard_normal(3) if sd else np.zeros(3)

    # -- publication -----------------------------------------------------------------------
    def describe(self, n_whiskers: int | None = None) -> dict[str, Any]:
        """Everything needed to regenerate this session exactly: seeds, profile, every draw.

        A JSON-serialisable dict: published on ``sim/variability`` and stored in bag metadata.
        """
        n = len(self.robot.whiskers) if n_whiskers is None else n_whiskers
        session = asdict(self.session)
        session['hall_gain_factor'] = session['hall_gain_factor'][:n]
        session['hall_offset'] = session['hall_offset'][:n]
        description: dict[str, Any] = _plain(
            {
                'profile': self.profile.name,
                'rig': self.rig,
                'robot_seed': self.robot.robot_seed,
                'session_seed': self.session.session_seed,
                'calibration_scale': self.profile.calibration[self.rig],
                'robot': [asdict(w) for w in self.robot.whiskers[:n]],
                'session': session,
                'magnitudes': {lv: {k: self.value(lv, k) for k in ks} for lv, ks in MAGNITUDES.items()},
            }
        )
        return description


def _plain(value: Any) -> Any:
    """Tuples and numpy scalars as lists and floats (for JSON and YAML)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, (np.integer, int)) and not isinstance(value, bool):
        return int(value)
    return value


class SensorNoise:
    """Streamed Hall noise beside the white part: 1/f (pink) noise and an offset random walk.

    The 1/f part is a sum of first-order low-pass (AR(1)) processes with corner frequencies one
    octave apart across ``band``, each of equal variance, whose sum has a 1/f spectrum within the
    band (about +/-1 dB); ``pink_std`` is the standard deviation of the sum. The walk adds
    ``walk_std * sqrt(sample_period)`` per sample. State carries across batches and every
    sample takes the same random numbers and the same arithmetic however the stream is cut into
    batches, so the noise is bit for bit independent of the batch sizes (a batch of 1 sample,
    of one duty cycle or of a whole recording): a simulator stepped in batches reproduces one
    stepped sample by sample.
    """

    def __init__(
        self,
        *,
        n_whiskers: int,
        sample_period: float,
        pink_std: float,
        walk_std: float,
        band: tuple[float, float],
        rng: np.random.Generator,
    ) -> None:
        self.shape = (n_whiskers, 2)
        self.rng = rng
        self.pink_std = float(pink_std)
        self.walk_step = float(walk_std) * math.sqrt(sample_period)
        lo, hi = band
        hi = min(hi, 0.45 / sample_period)
        octaves = max(1, int(math.ceil(math.log2(hi / lo))))
        corners = lo * 2.0 ** np.arange(octaves + 1)
        self.poles = np.exp(-2.0 * math.pi * corners * sample_period)  # (K,)
        # Each pole's stationary variance is pink_std^2 / K: innovation sd = that * sqrt(1 - a^2).
        k = self.poles.size
        self.innovation = self.pink_std / math.sqrt(k) * np.sqrt(1.0 - self.poles**2)
        self.state = (
            self.rng.standard_normal((*self.shape, k)) * (self.pink_std / math.sqrt(k))
            if self.pink_std > 0
            else np.zeros((*self.shape, k))
        )
        self.walk = np.zeros(self.shape)
        self._poles_flat = np.tile(self.poles, n_whiskers * 2)  # as the state, flat

    def sample(self, n: int) -> np.ndarray:
        """The next ``n`` samples (n, W, 2) [V]."""
        k = self.poles.size
        z = self.rng.standard_normal((n, *self.shape, k + 1))  # per sample: K pole inputs, 1 walk step
        out = np.zeros((n, *self.shape))
        if n == 0:
            return out
        if self.pink_std > 0:
            out += self._pink(z[..., :-1] * self.innovation)
        if self.walk_step > 0:
            out += self._walk(z[..., -1] * self.walk_step)
        return out

    def _pink(self, e: np.ndarray) -> np.ndarray:
        """The 1/f part (m, W, 2) from the poles' innovations ``e`` (m, W, 2, K).

        Each pole runs its recursion ``x_t = a x_(t-1) + e_t`` one sample after the other (a
        closed form over a batch would round differently for every way of cutting the stream);
        the loop costs under a microsecond per sample, a small part of the physics. It runs in
        place on a copy of the innovations (``row += a * previous``, the same product and sum),
        with the ufuncs' output given positionally: the cheapest per-sample form found.
        """
        x: np.ndarray = e.reshape(e.shape[0], -1).copy()  # one row per sample: (W, 2, K) flat, the innovations
        previous: np.ndarray = self.state.reshape(-1)
        poles = self._poles_flat
        product = np.empty_like(previous)
        multiply, add = np.multiply, np.add
        for row in x:
            multiply(previous, poles, product)
            add(product, row, row)
            previous = row
        rows = x.reshape(e.shape)
        self.state = rows[-1].copy()
        pink: np.ndarray = rows.sum(axis=-1)  # per sample and axis over the poles: the same for any batch
        return pink

    def _walk(self, steps: np.ndarray) -> np.ndarray:
        """The offset walk (m, W, 2) after each of ``steps`` (m, W, 2): a running sum continued
        from the last batch's end, added in sample order (``cumsum`` is sequential)."""
        walk = np.cumsum(np.concatenate([self.walk[None], steps]), axis=0)[1:]
        self.walk = walk[-1].copy()
        return walk
