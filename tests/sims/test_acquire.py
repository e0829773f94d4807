"""sims.acquire: learning curves, samples, ground truth, reaches and acquisitions on the MJX
platforms, against the law objects' own laws (stiffjax.laws), the finger's geometry and settled
reaches of the same physics; on pin beds, the held press against their settled truth.  Every
call runs a program of tests/sims/conftest.py (N objects a call)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import sims
import stiffjax as sj
from sims import physical, program
from stiffjax import laws
from stiffjax.sensor import IDEAL, SensorModel

from .support import FC, TARGET, N, object_dtheta, take, with_fields


def test_learning_curves_monotonic_from_contact_and_law_shaped(law_plat, law_objs, law_curves):
    cdF, cdt = law_curves
    assert cdF.shape == cdt.shape == (N, 32)
    np.testing.assert_allclose(cdF[0], 10.0 * np.arange(1, 33) / 32, rtol=1e-6)
    assert np.all(np.diff(cdt, axis=1) > 0) and np.all(np.diff(cdF, axis=1) > 0)
    # starts at first contact: the curve follows the object's law from F_0,
    # so it passes through (0, 0); the first point is a small fraction of the press
    ref = object_dtheta(law_plat, law_objs, cdF)
    np.testing.assert_allclose(cdt, ref, rtol=0.03, atol=0.02)
    assert np.all(cdt[:, 0] < 0.2 * cdt[:, -1])
    # Fig. 2: shapes differ by family.  Normalised displacement at half force:
    # power (0.5)^(1/n), exponential ln(1 + (e^c - 1)/2)/c, linear 1/2.
    half = cdt[:, 15] / cdt[:, -1]
    ref_half = ref[:, 15] / ref[:, -1]
    np.testing.assert_allclose(half, ref_half, atol=0.01)
    assert half[0] > 0.7 and half[2] > 0.7  # power n=2.2 and exponential c=3: steep late
    assert abs(half[4] - 0.5) < 0.02 and abs(half[5] - 0.5) < 0.02  # linear
    # the map learns from them directly
    tmap = sj.learn_map(cdF, cdt, rows=16, capacity=8)
    assert int(tmap.size) == N


def test_position_sampling_uses_eq1_and_spreads(law_plat, law_objs, law_curves):
    cdF, cdt = law_curves
    policy = sj.fit_position_policy(cdF, cdt, n=3)
    sdF, sdt = sims.acquire_samples(
        law_plat, law_objs, mode="position", n=3, policy=policy, sensor=IDEAL
    )
    assert sdF.shape == sdt.shape == (N, 3)
    # each commanded increment is Eq. 1 applied to the measured sample before it
    np.testing.assert_allclose(sdt[:, 0], float(policy.first_step), rtol=1e-6)
    for k in range(2):
        step = np.asarray(sj.next_step(policy, jnp.asarray(sdF[:, k]), jnp.asarray(sdt[:, k])))
        np.testing.assert_allclose(sdt[:, k + 1], sdt[:, k] + step, rtol=1e-5, atol=1e-5)
    # the measured force is the object's law at that displacement
    np.testing.assert_allclose(sdt, object_dtheta(law_plat, law_objs, sdF), rtol=0.03, atol=0.02)
    # spread over the force range: increasing, the last well up the range
    assert np.all(np.diff(sdF, axis=1) > 0)
    assert np.all(sdF[:, -1] > 2.0) and np.all(sdF[:, -1] < 10.0)
    assert np.all(sdF[:, -1] > 2.0 * sdF[:, 0])


def test_force_sampling_hits_levels_within_resolution(law_plat, law_objs):
    levels = np.array([1.5, 3.0, 4.5], np.float32)
    coarse = SensorModel(noise_std=0.0, resolution=0.05, saturation=25.0)
    sdF, sdt = sims.acquire_samples(law_plat, law_objs, mode="force", levels=levels, sensor=coarse)
    np.testing.assert_array_equal(sdF, np.broadcast_to(levels, (N, 3)))
    # where the samples were taken (absolute positions) against the true force
    # there, from a dense noise-free press of the same objects
    q = program.run(
        law_plat,
        program.make_jobs(law_objs, jax.random.PRNGKey(0), levels=levels),
        program.make_shared(None, coarse, FC),
    )
    pos = np.asarray(q.theta0)[:, None] + sdt
    dense = np.linspace(0.1, 6.0, 64)
    r = program.run(
        law_plat,
        program.make_jobs(law_objs, jax.random.PRNGKey(0), levels=dense),
        program.make_shared(None, IDEAL, FC),
    )
    pos_true = np.asarray(r.theta0)[:, None] + np.asarray(r.levels_dtheta)
    f_true = np.array([np.interp(p, pt, dense) for p, pt in zip(pos, pos_true)])
    assert np.all(np.abs(f_true - levels) <= coarse.resolution + 1e-3)


def test_ground_truth_inverts_reach(law_plat, law_objs):
    target = np.array([2.0, 5.0, 8.0, 3.0, 6.0, 4.0])
    truth, ok = sims.ground_truth(law_plat, law_objs, target)
    assert ok.all()
    np.testing.assert_allclose(sims.reach(law_plat, law_objs, truth), target, rtol=0.01)
    # the dense press alone (no settled refinement) is within 1.5 %
    press, _ = sims.ground_truth(law_plat, law_objs, target, refine=0)
    np.testing.assert_allclose(sims.reach(law_plat, law_objs, press), target, rtol=0.015)
    # and it is the object's law (independent reference)
    ref = np.array(
        [
            object_dtheta(law_plat, take(law_objs, slice(i, i + 1)), [[t]])[0, 0]
            for i, t in enumerate(target)
        ]
    )
    np.testing.assert_allclose(truth, ref, rtol=0.03, atol=0.02)


def test_acquire_one_press_matches_separate_calls(law_plat, law_objs, law_curves):
    cdF, cdt = law_curves
    policy = sj.fit_position_policy(cdF, cdt, n=3)
    acq = sims.acquire(law_plat, law_objs, policy=policy, target_force=5.0, sensor=IDEAL)
    assert acq.reachable.all() and np.all(acq.steps < law_plat.max_steps)
    np.testing.assert_allclose(acq.curves_dtheta, cdt, rtol=1e-5, atol=1e-6)
    sdF, sdt = sims.acquire_samples(
        law_plat, law_objs, mode="position", n=3, policy=policy, sensor=IDEAL
    )
    np.testing.assert_allclose(acq.samples_dtheta, sdt, rtol=1e-5)
    press, _ = sims.ground_truth(law_plat, law_objs, 5.0, refine=0)
    np.testing.assert_allclose(acq.truth_dtheta, press, rtol=1e-5)
    stream = sims.to_stream(acq, 5.0)
    assert stream.curves_dF.shape == (N, 32) and stream.target_dF.shape == (N,)


def test_noisy_position_samples_never_read_below_contact(gripper):
    # A tiny first step samples just past contact, where a 0.1 N noisy reading can fall below F_0:
    # the sample is a zero increment, never a negative one (the estimator rejects ΔF < 0).

    plat = gripper
    tr = laws.training_objects(8)
    policy = sj.fit_position_policy(
        *sims.learning_curves(plat, tr, max_force=10.0, points=32, sensor=IDEAL, batch=N), n=3
    )
    policy = policy._replace(first_step=policy.first_step * 0.05)
    objs = laws.sample_objects(jax.random.PRNGKey(5), 64)
    sdF, _ = sims.acquire_samples(
        plat,
        objs,
        mode="position",
        n=3,
        policy=policy,
        sensor=SensorModel(0.1, 0.0),
        key=jax.random.PRNGKey(1),
        on_unreachable="nan",
        batch=N,  # the fixtures' program: 11 calls of N (the keys are per object, not per call)
    )
    ok = np.isfinite(sdF)
    assert ok.mean() > 0.9
    assert np.all(sdF[ok] >= 0.0) and np.any(
        sdF[ok] == 0.0
    )  # without the clamp: 3 negative samples here


def test_bad_inputs_raise_clear_value_errors(law_objs):
    g = sims.load("gripper")
    bad = law_objs._replace(p1=law_objs.p1.at[2].set(-1.0))
    with pytest.raises(ValueError, match="finite and positive"):
        sims.learning_curves(g, bad)
    with pytest.raises(ValueError, match="saturation"):
        sims.ground_truth(g, law_objs, 30.0)  # default sensor saturates at 25 N
    with pytest.raises(ValueError, match="actuators"):
        sims.ground_truth(sims.load("finger"), law_objs, 30.0, sensor=SensorModel(saturation=100.0))
    with pytest.raises(ValueError, match=r"\[n_objects\]"):
        sims.learning_curves(g, jax.tree_util.tree_map(lambda x: x.reshape(2, 3), law_objs))
    with pytest.raises(ValueError, match="one value per object"):
        sims.reach(g, law_objs, np.ones(4))
    with pytest.raises(ValueError, match="stroke"):
        sims.reach(g, law_objs, 100.0)
    with pytest.raises(ValueError, match="too stiff"):
        stiff = law_objs._replace(
            family=law_objs.family.at[0].set(2),
            p1=law_objs.p1.at[0].set(500.0),
            p2=law_objs.p2.at[0].set(1.0),
        )
        sims.learning_curves(g, stiff)
    with pytest.raises(ValueError, match="PositionPolicy"):
        sims.acquire_samples(g, law_objs, mode="position")
    with pytest.raises(ValueError, match="mode"):
        sims.acquire_samples(g, law_objs, mode="torque")
    with pytest.raises(ValueError, match="strictly increasing"):
        sims.acquire_samples(g, law_objs, mode="force", levels=[3.0, 1.0])


def test_unreachable_object_is_flagged_not_made_up(finger, law_objs):
    f = finger
    # object 1 becomes a very soft linear spring: 5 N needs 50 mm, the
    # finger's stroke (15 degrees) gives the tip 26 mm
    soft = law_objs._replace(
        family=law_objs.family.at[1].set(2),
        p1=law_objs.p1.at[1].set(0.1),
        p2=law_objs.p2.at[1].set(1.0),
    )
    truth, ok = sims.ground_truth(f, soft, 5.0)
    assert not ok[1] and np.isnan(truth[1])
    assert ok[[0, 2, 3, 4, 5]].all() and np.all(np.isfinite(truth[[0, 2, 3, 4, 5]]))
    with pytest.raises(ValueError, match="could not finish"):
        sims.learning_curves(f, soft, max_force=5.0, on_unreachable="raise")
    with pytest.warns(UserWarning, match="1 of 6 object"):  # the default: NaN rows, counted
        dF, dth = sims.learning_curves(f, soft, max_force=5.0, sensor=IDEAL)
    assert np.all(np.isnan(dth[1])) and np.all(np.isfinite(dth[[0, 2]]))


def test_held_learning_press_reads_the_settled_truth(phys_plat, beds, pressed):
    """Every row of a held press is read settled: at ΔF_T (its top row) its Δθ is the
    settled truth's within 0.5 % (foam, layered) and 1 % (viscoelastic: the truth's 0.2 s
    hold after one reach against a stop-by-stop press)."""
    assert np.isclose(pressed["held_dF"][0, -1], TARGET)
    err = pressed["held_dt"][:, -1] / pressed["truth"] - 1.0
    visco = np.asarray(beds.family) == physical.VISCOELASTIC
    assert np.all(np.abs(err[~visco]) < 0.005), err
    assert np.all(np.abs(err[visco]) < 0.01), err
    # the moving press reads the same objects short of the truth (its rate bias)
    moving = pressed["cdt"][:, 15] / pressed["truth"] - 1.0
    assert np.all(moving < -0.004), moving


def test_object_the_platform_cannot_press_through_is_flagged_not_made_up(phys_plat, beds, pressed):
    """A bed too soft for 10 N within the stroke: a NaN row flagged STROKE, and counted
    (``on_unreachable="raise"`` raises the same message: the law finger's
    test_unreachable_object_is_flagged_not_made_up)."""
    soft = with_fields(
        beds, k_pin=np.where(np.arange(N)[:, None] == 2, beds.k_pin / 200, beds.k_pin)
    )
    soft = with_fields(
        soft, k_arm=np.where(np.arange(N)[:, None] == 2, soft.k_arm / 200, soft.k_arm)
    )
    with pytest.warns(UserWarning, match=r"1 of \d+ object\(s\) could not finish.*end of stroke"):
        _, cdt = sims.learning_curves(
            phys_plat, soft, 10.0, 32, sensor=IDEAL, batch=N
        )  # NaN: default
    assert np.all(np.isnan(cdt[2])) and np.all(np.isfinite(np.delete(cdt, 2, axis=0)))
