"""Hall-effect sensor model: linear map, coupling, quantisation, saturation, seeded noise."""

import numpy as np
import pytest

from whisker_sim.hall import HallSensorModel


def _model(**overrides):
    params = dict(
        gain=[40.0, 20.0],
        offset=[2.5, 2.4],
        coupling=[[1.0, 0.05], [0.1, 1.0]],
        noise_std=0.0,
        quantisation=0.001,
        rails=[0.0, 5.0],
        seed=3,
    )
    params.update(overrides)
    return HallSensorModel(**params)


def test_linear_map_with_cross_axis_coupling():
    hall = _model()
    volts = hall(np.array([[0.01, 0.0], [0.0, 0.02]]))
    # x only: x = 2.5 + 40 * 0.01; y = 2.4 + 20 * 0.1 * 0.01
    assert volts[0] == pytest.approx([2.9, 2.42], abs=1e-12)
    # y only: x = 2.5 + 40 * 0.05 * 0.02; y = 2.4 + 20 * 0.02
    assert volts[1] == pytest.approx([2.54, 2.8], abs=1e-12)


def test_quantisation_step_is_one_millivolt():
    hall = _model(coupling=[[1.0, 0.0], [0.0, 1.0]])
    theta = np.linspace(0.0, 0.001, 4001)  # 0 .. 40 mV in x, finer than the step
    volts = hall(np.stack([theta, np.zeros_like(theta)], axis=1))[:, 0]
    steps = np.unique(np.round(np.diff(volts), 9))
    assert set(steps) == {0.0, 0.001}
    assert np.allclose(volts / 0.001, np.round(volts / 0.001))
    assert np.abs(volts - (2.5 + 40.0 * theta)).max() <= 0.0005 + 1e-12


def test_saturation_at_the_rails():
    hall = _model()
    volts = hall(np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 10.0], [0.0, -10.0]]))
    assert volts[0, 0] == 5.0 and volts[1, 0] == 0.0
    assert volts[2, 1] == 5.0 and volts[3, 1] == 0.0


def test_noise_is_seeded_and_has_the_configured_spread():
    theta = np.zeros((20000, 4, 2))
    a = _model(noise_std=0.002, seed=7)(theta)
    b = _model(noise_std=0.002, seed=7)(theta)
    c = _model(noise_std=0.002, seed=8)(theta)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    # std of noise plus uniform quantisation error: sqrt(0.002^2 + 0.001^2 / 12)
    assert a[..., 0].std() == pytest.approx(np.sqrt(0.002**2 + 0.001**2 / 12), rel=0.03)
    assert a[..., 0].mean() == pytest.approx(2.5, abs=1e-4)


def test_reseed_restarts_the_noise_stream():
    hall = _model(noise_std=0.001, seed=5)
    first = hall(np.zeros((100, 2)))
    hall.reseed(5)
    assert np.array_equal(hall(np.zeros((100, 2))), first)


def test_inverse_recovers_the_deflection():
    hall = _model()
    theta = np.array([[0.003, -0.002], [0.0, 0.01]])
    assert hall.deflection_of(hall.ideal(theta)) == pytest.approx(theta)


@pytest.mark.parametrize(
    'bad, message',
    [(dict(quantisation=0.0), 'quantisation'), (dict(noise_std=-1.0), 'noise_std'), (dict(rails=[5.0, 0.0]), 'rails')],
)
def test_bad_parameters_are_rejected(bad, message):
    with pytest.raises(ValueError, match=message):
        _model(**bad)
