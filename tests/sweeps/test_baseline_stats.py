"""The baselines study's object groups and percentiles (sweeps.baseline_stats), on hand-made
objects."""

from types import SimpleNamespace

import numpy as np

from sweeps import baseline_stats as bs


def test_group_masks_of_hand_made_objects():
    args = SimpleNamespace(delta=(2.0, 12.0), train_fams=("power", "exponential"))
    power, expo, linear = (bs.FAMILY_CODES[f] for f in ("power", "exponential", "linear"))
    family = np.array([power, expo, linear, power, power])
    delta_ref = np.array([5.0, 12.0, 6.0, 20.0, np.nan])  # in, edge (in), in, out, unknown
    samples_dF = np.array([[1.0, 2.0, 3.0]] * 5)
    target_dF = np.array([2.5, 8.0, 3.0, 9.0, 1.0])
    truth = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    truth[2] = np.nan  # no ground truth: in no group
    m = bs.group_masks(family, delta_ref, samples_dF, target_dF, truth, args)
    assert set(m) == set(bs.GROUPS)
    np.testing.assert_array_equal(m["all"], [1, 1, 0, 1, 1])
    np.testing.assert_array_equal(m["in_envelope"], [1, 1, 0, 0, 0])
    np.testing.assert_array_equal(m["out_envelope"], [0, 0, 0, 1, 0])
    np.testing.assert_array_equal(m["interpolate"], [1, 0, 0, 0, 1])
    np.testing.assert_array_equal(m["extrapolate"], [0, 1, 0, 1, 0])
    np.testing.assert_array_equal(m["familiar"], [1, 1, 0, 0, 0])
    np.testing.assert_array_equal(m["unfamiliar"], [0, 0, 0, 1, 1])
    np.testing.assert_array_equal(m["power"], [1, 0, 0, 1, 1])
    np.testing.assert_array_equal(m["linear"], [0, 0, 0, 0, 0])


def test_percentiles_count_a_nonfinite_error_as_infinite():
    assert bs._pct(np.array([1.0, 2.0, 3.0]), 50) == 2.0
    assert bs._pct(np.array([1.0, np.nan, np.inf]), 50) == np.inf
    assert bs._pct(np.array([1.0, 2.0, np.nan]), 25) == 1.5  # rank 0.5: both entries finite
    assert np.isnan(bs._pct(np.array([]), 50))
