"""sims.cpress: the press program on MuJoCo C gives the MJX program's curves and ground truth on the
same pin beds (float64 C against float32 JAX), on both platforms."""

import numpy as np

from sims import cpress

from .support import TARGET, N, take


def test_learning_curves_match_mujoco_c(case):
    """The same MJCF and parameters stepped by mj_step (float64 C) give the same curve: every
    bed's rows within 0.2 % of the curve's span (median) and 2 % (each row).

    (Relative to the span: a moving press's first rows lie within a few steps of contact, where
    float32 against float64 moves a crossing by a fraction of a step.  The gripper's
    viscoelastic bed is chaotic in float32 there: one ulp of its contact point (0.35919175
    against 0.35919178 mm) moved its rows 3-6 by up to 1.5 % of the span, 0.27 N on C's curve,
    and back to 0.1 % from row 7 on.)"""
    plat, objs, n = case["plat"], case["objs"], len(case["truth"])
    eng = cpress.Engine(plat, n, nthread=1)
    _, c_dt = cpress.c_learning_curves(eng, objs, 10.0, 32)
    rel = np.abs(case["cdt"] - c_dt) / c_dt[:, -1:]
    assert np.all(np.nanmedian(rel, axis=1) < 2e-3), np.nanmedian(rel, axis=1)
    assert np.nanmax(rel) < 0.02, np.nanmax(rel, axis=1)
    # and the settled force MuJoCo C reaches at MJX's ground truth
    f, st = cpress.c_reach(eng, objs, case["truth"])
    assert np.all(st == 0)
    np.testing.assert_allclose(f, TARGET, rtol=0.01)


def test_c_readings_draw_the_noise_mjx_draws():
    """``c_run(seed=None)`` reads through the sensor with each job's key as the press program
    does (``read_force(sensor, fold_in(key, t), ft)``, stiffjax.sensor): the same standard
    normal at every step, across the draws' block boundary."""
    import jax

    from sims import program
    from stiffjax.sensor import SensorModel, read_force

    keys = program.object_keys(jax.random.PRNGKey(11), 5)
    noise = cpress._Noise(keys, 5, seed=None)
    unit = SensorModel(noise_std=1.0, resolution=0.0, saturation=float("inf"))
    for t in (0, 1, 7, cpress.NOISE_BLOCK - 1, cpress.NOISE_BLOCK, 3 * cpress.NOISE_BLOCK + 5):
        z = noise.at(t)
        ref = [
            float(read_force(unit, jax.random.fold_in(k, t), np.float32(100.0))) - 100.0
            for k in keys
        ]
        np.testing.assert_allclose(z, ref, atol=2e-5)  # (float32 rounding of 100 + z)
    # the NumPy generator of the C twin is another stream
    assert not np.allclose(cpress._Noise(keys, 5, seed=0).at(0), noise.at(0), atol=1e-3)


def test_c_curves_take_typed_keys():
    """``learning_curves(engine="c")`` with a typed key reads the draws of its raw bits (as the
    press program does with either)."""
    import jax

    import sims
    from sims import physical
    from stiffjax.sensor import SensorModel

    plat = sims.load("finger", objects="physics", grid=(3, 3))
    beds = physical.training_objects(2, grid=(3, 3))
    kw = dict(sensor=SensorModel(), engine="c", nthread=1)
    typed = sims.learning_curves(plat, beds, 1.0, 4, key=jax.random.key(1), **kw)
    raw = sims.learning_curves(plat, beds, 1.0, 4, key=jax.random.PRNGKey(1), **kw)
    for a, b in zip(typed, raw):
        np.testing.assert_array_equal(a, b)


def test_noisy_held_curves_on_c_are_mjx_s(phys_plat, beds):
    """``learning_curves(engine="c")`` on the sensor's real noise, held: MuJoCo C reads each
    stop with MJX's draws, so its curves are MJX's to the physics' precision (float64 against
    float32): each row within 0.2 % of the curve's span, 0.05 % median (measured: 0.061 % and
    0.016 %; another key's draws give 0.15 % and 0.033 %)."""
    import jax

    import sims

    beds = take(beds, slice(0, 3))  # foam, layered, viscoelastic
    kw = dict(sensing="held", key=jax.random.PRNGKey(5))
    _, mjx_dt = sims.learning_curves(phys_plat, beds, TARGET, 8, batch=N, **kw)
    _, c_dt = sims.learning_curves(phys_plat, beds, TARGET, 8, engine="c", nthread=1, **kw)
    rel = np.abs(c_dt - mjx_dt) / mjx_dt[:, -1:]
    assert np.all(np.isfinite(rel))
    assert rel.max() < 2e-3 and np.median(rel) < 5e-4, rel
