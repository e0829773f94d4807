"""sims.cpress: the press program on MuJoCo C gives the MJX program's curves and ground truth on the
same pin beds (float64 C against float32 JAX), on both platforms."""

import numpy as np

from sims import cpress

from .support import TARGET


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
