"""Closed-loop grasp metrics (stiffjax.grasp_metrics) on hand-made trajectories and batches: the
settling time and whether the run settled, the overshoot, a batch's summary over its usable
objects, the learning fields of a stream."""

import jax
import numpy as np
import pytest

import stiffjax as sj
from stiffjax.grasp_metrics import GraspOut, learned_fields, overshoot, settle_time, summarize


def test_settle_time_is_the_first_time_after_the_last_excursion():
    t = np.arange(40) * 0.1
    step = np.ones(40)
    step[:4] = [0.0, 0.5, 0.9, 1.05]  # 1.05 is 5 % off the end value: out of a 2 % band
    ramp = np.linspace(0.0, 1.0, 40)  # still moving in the last 5 % (2 steps) of the run
    time, settled = jax.jit(settle_time)(np.stack([step, np.full(40, 2.0), ramp]), t, 0.02)
    np.testing.assert_allclose(time, [0.4, 0.0, 3.9], rtol=1e-6)
    assert np.asarray(settled).tolist() == [True, True, False]


def test_overshoot_above_the_end_value():
    x = np.array([[0.0, 1.2, 1.0], [0.0, 0.5, 1.0], [1.5, 3.0, 2.0]])
    np.testing.assert_allclose(overshoot(x), [0.2, 0.0, 0.5], atol=1e-7)


def _out(**fields):
    blank = dict.fromkeys(GraspOut._fields)
    blank.update(fields)
    return GraspOut(**blank)


def test_summary_counts_every_object_and_takes_statistics_over_the_usable_ones():
    out = _out(
        rel_error=np.array([0.01, 0.03, np.inf, 0.02]),
        status=np.array([0, 0, int(sj.Status.UNREACHABLE), 0]),
        novel=np.array([True, False, True, False]),
        learned=np.array([True, False, False, False]),
        presses=np.array([2, 1, 1, 1]),
        map_size=np.array([9, 9, 9, 9]),
        overshoot_theta=np.array([0.0, 0.01, 5.0, 0.002]),
        overshoot_F=np.array([0.003, 0.0, 5.0, 0.0]),
        settle_time=np.array([0.2, 0.4, 9.0, 0.3]),
        target_F=np.full(4, 8.0),
        force_at_estimate=np.array([8.08, 7.9, np.nan, 8.0]),
    )
    s = summarize(out)
    assert (s["n"], s["flagged"], s["map_size"]) == (3, 1, 9)
    assert (s["novel_fraction"], s["learned_fraction"]) == (0.5, 0.25)
    assert s["presses_per_object"] == 1.25
    # percentiles of the usable 1, 2, 3 %: median 2 %, p95 = 2 + 0.9 = 2.9 % (linear between ranks)
    assert s["median_err_pct"] == pytest.approx(2.0) and s["p95_err_pct"] == pytest.approx(2.9)
    assert s["max_overshoot_theta_pct"] == pytest.approx(1.0)
    assert s["max_overshoot_F_pct"] == pytest.approx(0.3)
    assert s["median_settle_s"] == pytest.approx(0.3) and s["p95_settle_s"] == pytest.approx(0.39)
    assert s["median_estimate_err_pct"] == pytest.approx(1.0)  # |8.08 - 8| / 8, 0.1 / 8, 0
    none = summarize(out._replace(rel_error=np.full(4, np.inf), force_at_estimate=None))
    assert none["n"] == 0 and "median_err_pct" not in none


def test_learned_fields_count_the_press_through_the_range():
    st = sj.StreamOut(
        dtheta=None,
        dp=None,
        column=None,
        novel=np.array([True, True, False]),
        added=np.array([True, False, False]),  # the second novel object found the map full
        map_size=np.array([9, 9, 9]),
        status=None,
        tmap=None,
    )
    novel, learned, size, presses = learned_fields(st, n_sample_presses=2)
    assert np.asarray(learned).tolist() == [True, False, False]
    assert np.asarray(presses).tolist() == [3, 2, 2] and np.asarray(size).tolist() == [9, 9, 9]
    assert np.asarray(novel).tolist() == [True, True, False]
