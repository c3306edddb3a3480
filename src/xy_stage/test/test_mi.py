"""Minimal-impingement detection rule."""

import numpy as np
import pytest

from xy_stage.mi import ONSET, RELEASE, ContactDetector


def _signal():
    rest = np.tile([1.5, 1.2], (300, 1))
    # ramp in x from sample 100 to 199 by 0.01 V/sample (magnitude 0.01*k), back down over 200..299
    rest[100:200, 0] += 0.01 * np.arange(100)
    rest[200:300, 0] += 0.01 * np.arange(100)[::-1]
    return rest


def test_onset_peak_and_release_indices():
    det = ContactDetector(threshold=0.305, baseline_samples=50, release_fraction=0.5, release_samples=5)
    events = det.update(_signal(), first_index=1000, first_time=2.0, sample_period=0.001)
    assert [e.kind for e in events] == [ONSET, RELEASE]
    onset, release = events
    # magnitude 0.01*k crosses 0.305 first at k = 31 -> sample 131
    assert onset.sample_index == 1131 and onset.time == pytest.approx(2.131)
    assert onset.magnitude == pytest.approx(0.31)
    # below 0.1525: falling part 0.01*(99 - j) < 0.1525 first at j = 84 -> sample 284
    assert release.sample_index == 1284 and release.onset_index == 1131
    assert release.peak_magnitude == pytest.approx(0.99) and release.peak_index in (1199, 1200)


def test_no_detection_during_baseline_and_resting_is_mean():
    sig = np.tile([1.0, 2.0], (40, 1))
    sig[:20] += 0.002
    det = ContactDetector(threshold=0.001, baseline_samples=40)
    assert det.update(sig, first_index=0, first_time=0.0, sample_period=0.001) == []
    np.testing.assert_allclose(det.resting, [1.001, 2.001])


def test_ringing_around_threshold_is_one_contact():
    det = ContactDetector(
        threshold=0.2, baseline_samples=1, release_fraction=0.5, release_samples=10, resting=(0.0, 0.0)
    )
    t = np.arange(500)
    mag = 0.25 + 0.1 * np.sin(2 * np.pi * t / 20)  # dips to 0.15 > 0.1 release level
    hall = np.stack([mag * 0.6, mag * 0.8], axis=1)
    events = det.update(hall, first_index=0, first_time=0.0, sample_period=0.001)
    assert [e.kind for e in events] == [ONSET]
    assert det.in_contact and det.last_magnitude == pytest.approx(mag[-1])


def test_chunked_updates_equal_one_update():
    sig = _signal()
    a = ContactDetector(threshold=0.305, baseline_samples=50, release_samples=5)
    b = ContactDetector(threshold=0.305, baseline_samples=50, release_samples=5)
    whole = a.update(sig, first_index=0, first_time=0.0, sample_period=0.001)
    parts = []
    for k in range(0, 300, 7):
        parts += b.update(sig[k : k + 7], first_index=k, first_time=k * 0.001, sample_period=0.001)
    assert [(e.kind, e.sample_index, e.peak_magnitude) for e in whole] == [
        (e.kind, e.sample_index, e.peak_magnitude) for e in parts
    ]


@pytest.mark.parametrize(
    'kwargs, match',
    [
        ({'threshold': 0.0}, 'threshold'),
        ({'threshold': 0.1, 'release_fraction': 1.5}, 'release_fraction'),
        ({'threshold': 0.1, 'baseline_samples': 0}, 'baseline_samples'),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ContactDetector(**kwargs)
