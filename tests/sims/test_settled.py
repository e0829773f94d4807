"""sims.settled: the settled searches (contact points, ground truth) on the pin beds of
tests/sims/conftest.py, against MuJoCo C's own searches and settled reaches."""

import numpy as np

import sims
from sims import cpress, physical, settled

from .support import TARGET


def test_contact_point_is_settled_at_f0_and_matches_mujoco_c(case):
    """θ_0 is where the *settled* force is F_0: a reach to Δθ = 0 from it settles at
    ΔF = 0 (to the search's 0.5 % of F_0), and MuJoCo C's own search finds the same point."""
    plat, objs, th0 = case["plat"], case["objs"], case["theta0"]
    n = len(th0)
    assert np.all(np.isfinite(th0)) and np.all(th0 > 0)
    eng = cpress.Engine(plat, n, nthread=1)
    c_th0 = cpress.c_contact_points(eng, objs)
    np.testing.assert_allclose(th0, c_th0, rtol=0.01)
    f, st = cpress.c_reach(eng, objs, np.zeros(n), theta0=th0)
    assert np.all(st == 0) and np.all(np.abs(f) < 0.01 * plat.contact_force + 1e-4), f


def test_contact_point_does_not_move_with_press_speed(case):
    """MuJoCo C's contact points at 0.1x and 2x the press speed agree within 0.1 % of
    Δθ_T: the point is read settled, so the approach's speed leaves it alone."""
    plat, objs = case["plat"], case["objs"]
    pts = [
        cpress.c_contact_points(
            cpress.Engine(
                sims.load(
                    plat.name, objects="physics", grid=plat.grid,
                    press_speed=f * plat.press_speed,
                ),
                len(case["truth"]),
                1,
            ),
            objs,
        )
        for f in (0.1, 2.0)
    ]  # fmt: skip
    moved = np.abs(pts[0] - pts[1]) / case["truth"]
    assert np.all(moved < 1e-3), moved


def test_ground_truth_is_settled_at_the_target(beds, pressed):
    """reach(truth) gives ΔF_T within the search tolerance (0.1 %) plus float32 jitter."""
    assert np.all(np.abs(pressed["resid"]) <= settled.TRUTH_RTOL)
    np.testing.assert_allclose(pressed["reached"], TARGET, rtol=2e-3)
    # a viscoelastic object relaxes during the hold: its truth lies well beyond the
    # press's crossing; elastic ones settle near it (the press's dynamics: pin
    # damping, contact softness and friction; up to 8 % on the stiffest)
    visco = np.asarray(beds.family) == physical.VISCOELASTIC
    ratio = pressed["truth"] / pressed["press_truth"]
    assert np.all(ratio[visco] > 1.05), ratio
    assert np.all(np.abs(ratio[~visco] - 1.0) < 0.1), ratio
