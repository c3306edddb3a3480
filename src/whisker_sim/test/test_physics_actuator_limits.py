"""Whisking motors' speed and acceleration limits, MuJoCo warnings and MuJoCo's log.

No accepted whisk command may destabilise the physics: a +0.8 -> -0.8 rad command due 1-5 ms
later (in range, so accepted) made MuJoCo's solve diverge ("Nan, Inf or huge value in QACC"),
MuJoCo reset the state silently and the Hall output jumped by 2.5 V or more. The servo targets
now follow the command at the motors' limits (robot.yaml ``g1_rig.whisking.max_speed``,
``max_acceleration``); the default whisk patterns stay inside them, unchanged to the bit; and
whatever still goes wrong in the physics comes back as ``PhysicsWarning`` records and log
messages, never as a ``MUJOCO_LOG.TXT`` in the working directory.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from whisker_common.package_files import load_defaults
from whisker_sim.config import ConfigError, load_robot_config
from whisker_sim.physics_log import LOGGER_NAME, PhysicsWarning, set_physics_log_sink
from whisker_sim.simulator import WhiskerSimulator
from whisker_sim.whisk_command import WhiskCommand, WhiskRateLimiter, parse_row_trajectory
from whisker_sim.whisk_pattern import WhiskParameters, WhiskPattern

CONFIG = load_robot_config()
WHISKING = CONFIG.g1_rig.whisking
MAX_SPEED = WHISKING.max_speed
MAX_ACCELERATION = WHISKING.max_acceleration
LO, HI = WHISKING.angle_range
PERIOD = CONFIG.simulation.sample_period
PERIOD_NS = round(PERIOD * 1e9)
QUANTUM = CONFIG.g1_rig.hall.quantisation
WHISK_DEFAULTS = load_defaults('whisker_sim', 'whisk_generator')  # the whisk generator's defaults
# The motors without limits: the simulator as it was before them.
UNLIMITED = CONFIG.with_overrides({'g1_rig.whisking.max_speed': 1e12, 'g1_rig.whisking.max_acceleration': 1e18})


def _step(sim: WhiskerSimulator, angles: np.ndarray, block: int = 10) -> np.ndarray:
    """Hall volts (n, W, 2) of ``angles`` (n,) played in batches of ``block`` samples (as the node)."""
    return np.concatenate(
        [
            sim.step_samples(len(angles[i : i + block]), whisk_angles=angles[i : i + block])
            for i in range(0, len(angles), block)
        ]
    )


def _largest_jump(volts: np.ndarray) -> float:
    """The largest change of any Hall output from one sample to the next [V]."""
    return float(np.abs(np.diff(volts, axis=0)).max())


def _press(samples: int = 300, hold: int = 200) -> np.ndarray:
    """Protract from rest to the range's end over ``samples`` (a raised cosine), then hold: the
    whiskers pressed hard on the default object, the worst start for a fast retraction."""
    phase = np.arange(samples) / samples
    return np.concatenate([HI * 0.5 * (1.0 - np.cos(np.pi * phase)), np.full(hold, HI)])


def _swing(ramp_ms: int, hold: int = 500) -> np.ndarray:
    """The bug's command: from the range's top to its bottom, due ``ramp_ms`` later, then held."""
    return np.concatenate([np.linspace(HI, LO, ramp_ms + 1)[1:], np.full(hold - ramp_ms, LO)])


@pytest.fixture(scope='module')
def normal_whisking_jump() -> float:
    """The largest Hall jump of normal whisking through the same angles: after the same press,
    six whisks over the whole range at the default whisk frequency (raised cosine, 2 Hz). Its
    contact events (a whisker snapping off the object) set the scale: about 0.6 V, differing by
    some 5 % from whisk to whisk."""
    sim = WhiskerSimulator(CONFIG)
    frequency = float(WHISK_DEFAULTS['frequency'])
    t = np.arange(round(6 / frequency / PERIOD)) * PERIOD
    whisks = LO + (HI - LO) * 0.5 * (1.0 + np.cos(2.0 * np.pi * frequency * t))
    volts = _step(sim, np.concatenate([_press(), whisks]))
    assert sim.take_physics_warnings() == [] and sim.whisk_limited_samples == 0
    return _largest_jump(volts)


# -- configuration ---------------------------------------------------------------------------
@pytest.mark.parametrize('key', ['max_speed', 'max_acceleration'])
@pytest.mark.parametrize('value', [0.0, -1.0, math.nan, math.inf, True, '25'])
def test_motor_limits_must_be_positive_finite_numbers(key, value):
    with pytest.raises(ConfigError, match=f'g1_rig.whisking.{key}'):
        CONFIG.with_overrides({f'g1_rig.whisking.{key}': value})


def test_motor_limits_are_required():
    bad = CONFIG.to_dict()
    del bad['g1_rig']['whisking']['max_speed']
    with pytest.raises(ConfigError, match='g1_rig.whisking.max_speed: missing'):
        WhiskerSimulator(bad)


# -- the limiter -------------------------------------------------------------------------------
def _play(limiter: WhiskRateLimiter, commands: np.ndarray, blocks: list[int]) -> np.ndarray:
    """The limited targets of ``commands`` (n, W), handed over in batches of the sizes in ``blocks``
    (cycled)."""
    out, start, k = [], 0, 0
    while start < len(commands):
        size = blocks[k % len(blocks)]
        out.append(limiter.limit(commands[start : start + size]))
        start += size
        k += 1
    return np.concatenate(out)


def test_limiter_obeys_speed_and_acceleration_and_lands_on_the_command():
    """Steps, the 1 ms swing and random in-range commands, different per actuator: the output
    never changes faster than max_speed or max_acceleration allow, never passes a step's
    target, lands on the command to the bit, and does not depend on how the samples are batched."""
    rng = np.random.default_rng(3)
    steps = np.repeat(rng.uniform(LO, HI, size=(12, 3)), 150, axis=0)  # a new step every 150 ms
    swing = np.concatenate([np.full((20, 3), HI), np.full((300, 3), LO)])
    jumpy = rng.uniform(LO, HI, size=(400, 3))  # a new target every sample
    commands = np.concatenate([swing, steps, jumpy, np.zeros((200, 3))])
    outputs = []
    for blocks in ([1], [10], [50], [7, 1, 23]):
        limiter = WhiskRateLimiter(
            3, max_speed=MAX_SPEED, max_acceleration=MAX_ACCELERATION, period=PERIOD, initial_angle=HI
        )
        outputs.append(_play(limiter, commands, blocks))
        assert limiter.at_rest_on(np.zeros(3))  # the final hold is reached and held
    for out in outputs[1:]:
        assert np.array_equal(out, outputs[0])
    out = outputs[0]
    path = np.concatenate([np.full((1, 3), HI), out])
    speed = np.diff(path, axis=0) / PERIOD
    acceleration = np.diff(np.concatenate([np.zeros((1, 3)), speed]), axis=0) / PERIOD
    assert np.abs(speed).max() <= MAX_SPEED * (1 + 1e-9)
    assert np.abs(acceleration).max() <= MAX_ACCELERATION * (1 + 1e-9)
    assert np.abs(speed).max() == pytest.approx(MAX_SPEED)  # the limits are used, not undercut
    # The step responses: monotonic from the start to each step's target (no overshoot), on it at the end.
    for k in range(12):
        first = len(swing) + 150 * k
        segment = out[first : first + 150]
        target = commands[first]
        start = out[first - 1]
        travelled = (segment - start) * np.sign(target - start)
        assert np.all(np.diff(travelled, axis=0) >= -1e-15)
        assert np.all(travelled <= np.abs(target - start) + 1e-12)
        assert np.array_equal(segment[-1], target)


def test_limiter_passes_a_command_within_the_limits_unchanged():
    """A command inside the limits comes back as the very same array (no copy, no rounding)."""
    t = np.arange(2000) * PERIOD
    commands = np.repeat((0.25 * np.sin(2.0 * np.pi * 2.0 * t))[:, None], 4, axis=1)
    limiter = WhiskRateLimiter(4, max_speed=MAX_SPEED, max_acceleration=MAX_ACCELERATION, period=PERIOD)
    for start in range(0, 2000, 10):
        batch = commands[start : start + 10]
        assert limiter.limit(batch) is batch
    assert limiter.limited_samples == 0
    with pytest.raises(ValueError, match='max_speed'):
        WhiskRateLimiter(4, max_speed=0.0, max_acceleration=1.0, period=PERIOD)


def test_servo_targets_of_a_held_command_follow_at_the_motor_limits():
    """set_whisk_angle holds a command; the servo targets reach it at the motors' pace; reset
    puts them back at rest."""
    sim = WhiskerSimulator(CONFIG)
    sim.set_whisk_angle(HI)
    assert np.array_equal(sim.whisk_target, np.full(4, HI))
    sim.step_samples(1)
    first = MAX_ACCELERATION * PERIOD**2  # one sample of full acceleration from rest
    assert sim.data.ctrl[sim._whisk_act] == pytest.approx(first)
    samples = math.ceil(HI / (MAX_SPEED * PERIOD) + MAX_SPEED / MAX_ACCELERATION / PERIOD) + 2
    sim.step_samples(samples)
    assert np.array_equal(sim.data.ctrl[sim._whisk_act], np.full(4, HI))
    assert sim.whisk_limited_samples > 0
    sim.reset()
    assert sim.whisk_limited_samples == 0 and not sim.data.ctrl.any() and not sim.whisk_target.any()
    stage = WhiskerSimulator(CONFIG, rig='stage')
    assert stage.whisk_target.size == 0 and stage.whisk_limited_samples == 0
    stage.step_samples(20)
    assert stage.take_physics_warnings() == []


# -- the bug: a fast in-range swing ------------------------------------------------------------
@pytest.mark.parametrize('ramp_ms', [1, 2, 5])
def test_fast_in_range_swing_stays_stable(ramp_ms, normal_whisking_jump):
    """+0.8 -> -0.8 rad due 1, 2 or 5 ms later, from whiskers pressed on the object: no MuJoCo
    warning, nothing non-finite, and no Hall jump larger than normal whisking through the same
    angles gives (without the limits: a diverging solve, a state reset and a jump of 2.5 V or more)."""
    sim = WhiskerSimulator(CONFIG)
    volts = _step(sim, np.concatenate([_press(), _swing(ramp_ms)]))
    assert sim.take_physics_warnings() == []
    assert np.all(np.isfinite(volts)) and np.all(np.isfinite(sim.data.qpos)) and np.all(np.isfinite(sim.data.qvel))
    assert sim.whisk_limited_samples > 0  # the limits did the work
    assert _largest_jump(volts) <= normal_whisking_jump + QUANTUM  # (+ a Hall ADC step: rounding)
    assert normal_whisking_jump < 1.0
    protraction = [sim.joint_names.index(f'{w}_protraction') for w in sim.whisker_names]
    assert sim.joint_positions()[protraction] == pytest.approx(LO, abs=0.01)  # and it got there


def test_unlimited_motors_destabilise_the_physics_and_the_warning_is_reported(tmp_path, monkeypatch, caplog):
    """The same swing without the motor limits (a config with overrides): MuJoCo's solve diverges,
    which comes back as a PhysicsWarning of the batch it happened in and as a message on the
    ``whisker_sim.physics`` logger, and no MUJOCO_LOG.TXT appears in the working directory."""
    monkeypatch.chdir(tmp_path)
    sim = WhiskerSimulator(UNLIMITED)
    assert sim.take_physics_warnings() == []  # the reset's settling was fine
    press = _press()
    _step(sim, press)
    assert sim.take_physics_warnings() == []
    with caplog.at_level(logging.WARNING, logger=LOGGER_NAME):
        volts = _step(sim, _swing(1))
    warnings = sim.take_physics_warnings()
    assert warnings and all(isinstance(w, PhysicsWarning) for w in warnings)
    bad = [w for w in warnings if w.name == 'mjWARN_BADQACC']
    assert bad and bad[0].count >= 1 and 0 <= bad[0].info < sim.model.nv
    swing_start = len(press) * PERIOD
    assert swing_start < bad[0].time <= swing_start + 0.05  # the batch of the swing (or the next few)
    assert 'QACC' in bad[0].text and 'mjWARN_BADQACC' in str(bad[0])
    assert sim.take_physics_warnings() == []  # taken: the list starts afresh
    assert _largest_jump(volts) >= 2.0  # what the limits prevent
    assert any(r.name == LOGGER_NAME and 'QACC' in r.getMessage() for r in caplog.records)
    assert not (tmp_path / 'MUJOCO_LOG.TXT').exists()
    assert sim.whisk_limited_samples == 0


def test_physics_log_sink_receives_mujoco_messages(tmp_path, monkeypatch):
    """A node points MuJoCo's messages at its own logger; a failing sink does not break stepping."""
    monkeypatch.chdir(tmp_path)
    received: list[str] = []
    previous = set_physics_log_sink(received.append)
    try:
        sim = WhiskerSimulator(UNLIMITED)
        _step(sim, np.concatenate([_press(), _swing(1)]))
        assert any('QACC' in message for message in received)

        def broken(message: str) -> None:
            raise RuntimeError('sink down')

        set_physics_log_sink(broken)
        sim.reset()
        _step(sim, np.concatenate([_press(), _swing(1)]))  # the sink raises: stepping goes on
        assert any(w.name == 'mjWARN_BADQACC' for w in sim.take_physics_warnings())
    finally:
        set_physics_log_sink(previous)
    assert not (tmp_path / 'MUJOCO_LOG.TXT').exists()


def test_warnings_of_a_rebuilt_scene_start_from_zero():
    """An unstable batch, then a reset and a scene change: only new warnings are reported."""
    sim = WhiskerSimulator(UNLIMITED)
    _step(sim, np.concatenate([_press(), _swing(1)]))
    assert sim.take_physics_warnings()
    sim.reset()
    sim.step_samples(50)
    sim.set_scene(object_name='hemicylinder_80')
    sim.step_samples(50)
    assert sim.take_physics_warnings() == []


# -- the default whisk patterns pass unchanged -------------------------------------------------
def _default_pattern_run(
    config: dict, mode: str, variability: str, seconds: float
) -> tuple[WhiskerSimulator, np.ndarray, np.ndarray, int]:
    """Whisk the default whisk_generator pattern in ``mode`` for ``seconds`` as the node graph
    does: each trajectory parsed and jittered by the robot's motors (``vary_whisk``) when the
    pattern sends it; in contact_modulated mode a contact onset ends the protraction at the
    sample it is seen (one-sample batches). Returns the simulator, the commanded angles (n, W),
    the Hall volts (n, W, 2) and how many protractions a contact ended."""
    p = WHISK_DEFAULTS
    params = WhiskParameters(
        frequency=float(p['frequency']),
        amplitude=float(p['amplitude']),
        setpoint=float(p['setpoint']),
        protraction_fraction=float(p['protraction_fraction']),
    )
    pattern = WhiskPattern(
        params,
        mode=mode,
        point_period_ns=round(float(p['trajectory_point_period']) * 1e9),
        start_delay_ns=round(float(p['start_delay']) * 1e9),
    )
    sim = WhiskerSimulator(config, variability=variability, robot_seed=2, session_seed=5, seed=7)
    command = WhiskCommand(len(sim.whisker_names))
    block = 1 if mode == 'contact_modulated' else 10

    def send(trajectories, now: int) -> None:
        for traj in trajectories:
            parsed = parse_row_trajectory(traj, sim.whisker_names, now_ns=now, angle_limits=(LO, HI))
            command.apply(sim.vary_whisk(parsed), now)

    angles, volts = [], []
    ended = 0
    touching = sim.in_contact()
    while sim.time < seconds:
        now = sim.sample_index * PERIOD_NS
        send(pattern.update(now)[1], now)
        if mode == 'contact_modulated':
            now_touching = sim.in_contact()
            if np.any(now_touching & ~touching):
                events, trajectories = pattern.contact(now)
                ended += len(events)
                send(trajectories, now)
            touching = now_touching
        batch = command.angles((sim.sample_index + np.arange(block)) * PERIOD_NS)
        angles.append(batch)
        volts.append(sim.step_samples(block, whisk_angles=batch))
    return sim, np.concatenate(angles), np.concatenate(volts), ended


@pytest.mark.parametrize('variability', ['ideal', 'realistic'])
@pytest.mark.parametrize('mode', ['open_loop', 'contact_modulated'])
def test_default_whisk_patterns_are_never_limited(mode, variability):
    """The default pattern, both modes, on the nominal and the realistic robot: the limits never
    engage and the Hall output and final state are bit for bit those of unlimited motors."""
    seconds = 2.2
    limited, commanded, volts, ended = _default_pattern_run(CONFIG, mode, variability, seconds)
    free, _, free_volts, _ = _default_pattern_run(UNLIMITED, mode, variability, seconds)
    assert limited.whisk_limited_samples == 0
    assert np.array_equal(volts, free_volts)
    assert np.array_equal(limited.data.qpos, free.data.qpos) and np.array_equal(limited.data.qvel, free.data.qvel)
    assert limited.take_physics_warnings() == []
    assert ended >= (3 if mode == 'contact_modulated' else 0)  # contacts did end protractions
    # Margin: the pattern uses a fraction of the limits.
    speed = np.diff(np.concatenate([np.zeros((1, commanded.shape[1])), commanded]), axis=0) / PERIOD
    acceleration = np.diff(np.concatenate([np.zeros((1, speed.shape[1])), speed]), axis=0) / PERIOD
    assert np.abs(speed).max() < 0.5 * MAX_SPEED
    assert np.abs(acceleration).max() < 0.5 * MAX_ACCELERATION
