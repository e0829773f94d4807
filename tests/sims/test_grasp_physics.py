"""The paper's closed loop on physics objects (pin beds) on the MJX finger (sims.grasp).

References independent of the loop: MuJoCo C on the same beds (its own contact search and settled
reach, sims.cpress), the muscle model's static balance at rest, and the beds' known sensing
biases.  The beds, platform and call shapes are tests/sims/test_physical.py's (training_objects(6),
chunk 6), so on one worker the press program and the contact points are shared with it.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import joint

sims = pytest.importorskip("sims")
from sims.finger_control import MJX_PARAMS  # noqa: E402

F_T = 5.0

NP = 6  # training_objects(6), chunk 6: tests/sims/test_physical.py's beds and press program
K_P = 0.3
TOP = 6.0  # the maps' force range [N]: 16 rows, so a held press makes ~16 stops


@pytest.fixture(scope="module")
def pin_beds():
    """Pin beds grasped at ΔF_T = 5 N with the map learned from their own presses: the six
    training beds (foam, layered, viscoelastic, twice, stiff to soft) with moving sensing, the two
    foam beds with held sensing (each stop read settled; grasped from the map as learned).  One
    press program (that of tests/sims/test_physical.py) and one closed loop (chunks of 6)."""
    from sims import physical

    plat = sims.load("finger", objects="physics", chunk=NP)
    objs = physical.training_objects(NP)
    foam = jax.tree_util.tree_map(lambda x: np.asarray(x)[[0, 3]], objs)
    # the muscle model's inverse (test_grasp.py: test_vam_learned_on_mjx_is_the_muscle_inverse)
    vam = sj.VAM(jnp.asarray([[1.0, 1 / 3, 0.0], [1.0, -1 / 3, 0.0]]), jnp.asarray(0, jnp.int32))
    out = {}
    for sensing, o, kw in (("moving", objs, {}), ("held", foam, {"learn_novel": False})):
        cdF, cdt = sims.learning_curves(plat, o, TOP, 16, sensing=sensing, batch=NP)
        tmap = sj.learn_map(cdF, cdt)
        out[sensing] = sims.grasp_mjx(
            plat, tmap, vam, o, F_T, K_P, sensing=sensing, batch=NP, t_end=0.6, **kw
        )
    return dict(plat=plat, objs=objs, foam=foam, out=out)


def test_physics_grasp_reads_the_settled_truth_of_mujoco_c(pin_beds):
    """The finger grasps pin beds whose force is MuJoCo's contact solver's: the grasp's settled
    (angle, force) is a settled state of MuJoCo C on the same bed, measured from MuJoCo C's own
    contact point, and at rest the muscle torque carries the hinge load over the 100 mm lever."""
    from sims import cpress

    plat, objs, o = pin_beds["plat"], pin_beds["objs"], pin_beds["out"]["moving"]
    assert np.all(o.status == 0), [sj.describe_status(int(s)) for s in o.status]
    eng = cpress.Engine(plat, NP, nthread=1)
    eng.set_objects(objs)
    theta0_c = cpress.c_contact_points(eng, objs)
    np.testing.assert_allclose(o.theta0, theta0_c, atol=0.01 * np.max(o.dtheta_T))
    f_c, st = cpress.c_reach(eng, objs, o.theta_end * plat.scale - theta0_c, theta0_c)
    assert np.all(st == 0)
    np.testing.assert_allclose(o.force, f_c, atol=0.01 * F_T)
    # static balance of the muscle model at rest: κ(K) (θ_c - θ) = L (ΔF + F_0), L = 100 mm, up
    # to what the dampers carry at the rest rule's speed (the pad below rest_speed: the hinge
    # below rest_speed / lever; muscle b(S) = b0 + 2 b1 K and the joint's own, plat.kd)
    kap = np.asarray(joint.stiffness_at(MJX_PARAMS, K_P))
    p = MJX_PARAMS
    damped = (p.b0 + 2 * p.b1 * K_P + 1e3 * plat.kd) * plat.rest_speed / plat.lever  # N·mm
    np.testing.assert_allclose(
        kap * (o.theta_cmd - o.theta_end),
        100.0 * (o.force + plat.contact_force),
        rtol=1e-3,
        atol=damped,
    )


def test_physics_grasp_error_held_against_moving(pin_beds):
    """Held sensing reads the settled truth, so the grasp reaches F_T; a moving press reads the
    beds high (their dampers, the contacts' velocity term), so its map aims short."""
    held, moving = pin_beds["out"]["held"], pin_beds["out"]["moving"]
    assert np.all(held.status == 0) and np.max(held.rel_error) < 0.01, held.force
    assert np.all(moving.force < F_T) and np.median(moving.rel_error) > 0.02, moving.force
    assert np.all(held.overshoot_F < 5e-3)
