"""Noisy presses as a robot records them: honest ones accepted at the sensor's true σ, a real
back-off refused with its time stamp, a contact point the noise cannot move.

The presses are drawn here (NumPy, an explicit seed) from two laws, F = k d^1.5 and
F = a (e^{b d} - 1), read at 500 Hz at 2 mm/s until the *measured* force reads 10 N (a force
controller), with Gaussian force noise: the reference is the law itself.
"""

import copy

import numpy as np
import pytest

from stiffjax.cli import bags, readings

F0, TOP, HZ, SPEED = 0.2, 10.0, 500.0, 2.0


def law(rng, i):
    if i % 2 == 0:
        k = rng.uniform(2.0, 9.0)
        return (lambda d: k * np.maximum(d, 0) ** 1.5), (lambda f: (f / k) ** (2 / 3))
    a, b = rng.uniform(0.3, 1.2), rng.uniform(1.0, 2.5)
    return (lambda d: a * np.expm1(b * np.maximum(d, 0))), (lambda f: np.log1p(f / a) / b)


def press_readings(rng, i, sigma, backoff_at=None):
    """One press from its contact point (where the law reads F0) to the controller's stop:
    Readings named by their time stamps; ``backoff_at``: a ΔF where the robot retreats by
    0.5 N and holds that 20 ms before pressing on."""
    force, deform = law(rng, i)
    d0 = deform(F0)
    t = np.arange(0.0, 5.0, 1.0 / HZ) + rng.uniform(0, 1.0 / HZ)
    d = d0 + SPEED * t
    f = force(d)
    if backoff_at is not None:
        k = int(np.argmax(f - F0 >= backoff_at))
        hold = int(0.020 * HZ)
        # the joint backs off by the deformation that takes 0.5 N, holds, then presses on
        back = deform(f[k] - 0.5)
        d = np.concatenate([d[:k], np.full(hold, back), d[k:] - d[k] + d[k]])
        t = np.arange(len(d)) / HZ + t[0]
        f = force(d)
    measured = f + rng.normal(0.0, sigma, f.shape)
    stop = int(np.argmax(measured >= TOP))
    stamps = [bags.stamp(int(round(s * 1e9))) for s in t[: stop + 1]]
    return [
        readings.Reading(at, readings.increment(at, "dF", m - F0, 6 * sigma), float(x - d0))
        for at, m, x in zip(stamps, measured[: stop + 1], d[: stop + 1])
    ], stamps


@pytest.mark.parametrize("sigma", [0.005, 0.02, 0.05])
def test_no_honest_press_is_refused_at_the_true_sigma(sigma):
    rng = np.random.default_rng(int(sigma * 1000))
    refused = []
    for i in range(200):
        pts, _ = press_readings(rng, i, sigma)
        try:
            p = readings.press("bag", f"p{i}", pts, sigma)
        except readings.PressRefused as e:
            refused.append(str(e))
            continue
        assert np.all(np.diff(p.dF) > 0) and np.all(np.diff(p.dtheta) > 0)
    assert refused == []


@pytest.mark.parametrize("sigma", [0.02, 0.05])
def test_a_real_back_off_is_refused_with_its_time_stamp(sigma):
    rng = np.random.default_rng(7)
    for i in range(4):
        pts, stamps = press_readings(rng, i, sigma, backoff_at=6.0)
        with pytest.raises(readings.PressRefused, match="backed off") as e:
            readings.press("bag", f"p{i}", pts, sigma)
        # the time stamp is one of the 20 ms the robot held backed off
        k = int(np.argmax(np.array([r.dF for r in pts]) >= 6.0 - 3 * sigma))
        held = stamps[k : k + int(0.020 * HZ) + 1]
        assert e.value.at in held and e.value.at in str(e.value)


@pytest.mark.parametrize("family", [0, 1])
def test_contact_point_from_the_ramp_is_unbiased(family):
    """θ0 where the ramp reads F0: bias <= 0.3 % of Δθ_T at σ = 0.02 N, its reported standard
    error the spread it has (the old crossing of one reading moved it by up to 1.8 %)."""
    sigma, target = 0.02, 5.0
    rng = np.random.default_rng(11 + family)
    errors, stds = [], []
    for i in range(200):
        force, deform = law(rng, family + 2 * i)
        t = np.arange(0.0, 4.0, 1.0 / HZ) + rng.uniform(0, 1.0 / HZ)
        x = -0.5 + SPEED * t  # from free space; contact at x = 0
        measured = force(x) + rng.normal(0.0, sigma, x.shape)
        stop = int(np.argmax(measured >= TOP))
        theta0, std = bags.ramp_contact(x[: stop + 1], measured[: stop + 1], F0, sigma)
        scale = deform(target) - deform(F0)
        errors.append((theta0 - deform(F0)) / scale * 100.0)
        stds.append(std / scale * 100.0)
    errors = np.array(errors)
    assert abs(np.mean(errors)) <= 0.3
    assert 0.5 < np.std(errors) / np.mean(stds) < 2.0


def test_samples_read_a_noisy_press_at_its_levels():
    """A sample at a force level, read at the true σ, is the law's Δθ there to well within one
    reading's noise (σ over the law's slope at the level), unbiased; the first reading at or
    above the level (the noise-free rule) carries about that whole noise."""
    sigma, levels = 0.02, np.array([1.6, 3.3, 4.9])
    rng = np.random.default_rng(5)
    fitted, first = [], []
    for i in range(60):
        _, deform = law(copy.deepcopy(rng), i)  # the law press_readings draws next
        pts, _ = press_readings(rng, i, sigma)
        p = readings.press("bag", f"p{i}", pts, sigma)
        truth = deform(F0 + levels) - deform(F0)
        # one reading's noise in Δθ: σ over the law's slope dF/dd at the level
        h = 1e-4
        noise = sigma * (deform(F0 + levels + h) - deform(F0 + levels - h)) / (2 * h)
        s = readings.at_levels(p, levels, sigma)
        assert np.array_equal(s.dF, levels) and np.all(np.diff(s.dtheta) > 0)
        fitted.append((s.dtheta - truth) / noise)
        f = readings.at_levels(p, levels)
        first.append((f.dtheta - (deform(F0 + f.dF) - deform(F0))) / noise)
    fitted, first = np.array(fitted), np.array(first)
    assert np.all(np.sqrt(np.mean(fitted**2, axis=0)) <= 0.5)
    assert np.all(np.abs(np.mean(fitted, axis=0)) <= 0.2)
    assert np.all(np.sqrt(np.mean(first**2, axis=0)) >= 0.6)
