"""sims.scene: the pin-bed scene's contact model (MuJoCo C on the MJCF it writes)."""

import numpy as np

from sims import cpress, scene


def test_settled_force_does_not_depend_on_friction(case, monkeypatch):
    """Elliptic friction cones: the normal compliance is solref / solimp alone, so the
    settled force at a fixed angle is the same at mu = 0.25 and 1.0 (MuJoCo C; the
    pyramidal cone's normal rows, regularised by 2 mu^2 R, changed it by 31-59 %)."""
    plat, objs = case["plat"], case["objs"]
    n = len(case["truth"])
    depth = case["theta0"] + case["truth"]  # from the start pose: ~5 N
    forces = []
    for mu in (0.25, 1.0):
        monkeypatch.setattr(scene, "FRICTION", mu)
        eng = cpress.Engine(plat, n, nthread=1)
        f, st = cpress.c_reach(eng, objs, depth, theta0=np.zeros(n))
        assert np.all(st == 0)
        forces.append(f + plat.contact_force)
    assert np.all(forces[0] > 4.0), forces[0]
    np.testing.assert_allclose(forces[1], forces[0], rtol=0.01)
