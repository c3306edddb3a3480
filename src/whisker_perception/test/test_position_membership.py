"""How training whisks are shared among position classes (labels.position_membership)."""

import numpy as np
import pytest

from whisker_perception.labels import position_group, position_membership

BIN = 0.0025


def test_box_is_the_papers_group_labels():
    disp = np.array([0.0, 0.0012, 0.0025, 0.0074, 0.0075, -0.0001])
    m = position_membership(disp, BIN, 3, kernel='box')
    groups = position_group(disp, BIN)
    for row, g in zip(m, groups):
        expected = np.zeros(3)
        if 0 <= g < 3:
            expected[g] = 1.0
        np.testing.assert_array_equal(row, expected)


def test_hat_interpolates_linearly_between_class_centres():
    # centres at 1.25, 3.75, 6.25 mm
    m = position_membership(np.array([0.00125, 0.0025, 0.003125, 0.00625, 0.0001]), BIN, 3, kernel='hat')
    np.testing.assert_allclose(m[0], [1.0, 0.0, 0.0])  # on a centre: that class alone
    np.testing.assert_allclose(m[1], [0.5, 0.5, 0.0])  # on a boundary: half to each neighbour
    np.testing.assert_allclose(m[2], [0.25, 0.75, 0.0])
    np.testing.assert_allclose(m[3], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(m[4], [0.54, 0.0, 0.0])  # below the first centre: its class only, less weight


def test_hat_weights_sum_to_one_between_the_outer_centres_and_vanish_outside_the_groups():
    disp = np.linspace(0.00125, 0.00625, 41)
    np.testing.assert_allclose(position_membership(disp, BIN, 3, kernel='hat').sum(axis=1), 1.0)
    outside = position_membership(np.array([-0.0005, 0.0076, 0.01]), BIN, 3, kernel='hat')
    np.testing.assert_array_equal(outside, 0.0)


def test_unknown_kernel_is_named():
    with pytest.raises(ValueError, match="position kernel must be one of .*'gauss'"):
        position_membership(np.zeros(1), BIN, 3, kernel='gauss')
