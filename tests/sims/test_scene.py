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


def _press(m, plat, steps=1500):
    """The bed pressed by a constant ~5 N command for ``steps`` steps (MuJoCo C, float64):
    the joint load every step and the final qpos."""
    import mujoco

    if plat.name == "gripper":
        ctrl = np.array([5.0, 5.0])
    else:
        tau = 5.0 * plat.lever
        ctrl = np.array([plat.co_contraction + tau / plat.moment_arm, plat.co_contraction])
    d = mujoco.MjData(m)
    d.qpos[list(plat.qpos_act)] = 1e-7
    d.ctrl[:] = ctrl
    qfrc = np.empty((steps, m.nv))
    for t in range(steps):
        mujoco.mj_step(m, d)
        qfrc[t] = d.qfrc_constraint
    load = -qfrc[:, list(plat.dof_act)]  # Platform.joint_load, in float64
    load = load.mean(axis=1) if plat.name == "gripper" else load[:, 0] / plat.lever
    return load, d.qpos.copy()


def test_the_scene_without_gravity_is_the_scene_with_it_compensated_and_preloaded():
    """The pin-bed scene has gravity off (``scene_xml``).  The same beds with gravity on, the
    robot's links and the arm nodes gravity-compensated and every pin's spring preloaded by its
    weight along the slide (the physical set-up it stands for, compiled from the scene's MJCF
    with those three changes), press the same: the joint load within 1e-7 N of ~5 N every
    step, the final pose within 1e-9 m (MuJoCo C, float64)."""
    import copy
    import re

    import jax
    import mujoco

    import sims
    from sims.physical import PIN_MASS
    from sims.scene import AXIS, base_fields, model_fields, scene_xml

    for name in ("finger", "gripper"):
        plat = sims.load(name, objects="physics")
        off_mj = plat.mj_model
        assert off_mj.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY
        assert plat.layout.axis_gravity == 0.0
        xml = scene_xml(name, plat.grid)
        xml, n_flag = re.subn(r'gravity="disable"', "", xml)
        xml, n_comp = re.subn(r'(<body name="(?:finger[_lr]*|node\d+)")', r'\1 gravcomp="1"', xml)
        assert n_flag == 1 and n_comp == len(plat.layout.pin_qpos) + (2 if name == "gripper" else 1)
        on_mj = mujoco.MjModel.from_xml_string(xml)
        g_axis = float(np.asarray(on_mj.opt.gravity) @ np.array(AXIS[name]))
        assert on_mj.ngravcomp == n_comp and (g_axis != 0.0) == (name == "finger")
        objs = sims.make_objects(
            jax.random.PRNGKey(7), 3, families=("foam", "layered", "viscoelastic"), grid=plat.grid
        )
        base = base_fields(off_mj)
        for i in range(3):
            o = jax.tree.map(lambda x: np.asarray(x)[i], objs)
            off, on = copy.copy(off_mj), copy.copy(on_mj)
            for m in (off, on):
                for k, v in model_fields(plat.layout, base, o, np).items():
                    getattr(m, k)[...] = v
            on.qpos_spring[list(plat.layout.pin_qpos)] = -PIN_MASS * g_axis / np.asarray(o.k_pin)
            (l_off, q_off), (l_on, q_on) = _press(off, plat), _press(on, plat)
            assert 4.0 < l_off[-1] < 6.0, l_off[-1]
            np.testing.assert_allclose(l_on, l_off, rtol=0, atol=1e-7)
            np.testing.assert_allclose(q_on, q_off, rtol=0, atol=1e-9)
