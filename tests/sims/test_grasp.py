"""Closed loop VAM + GO + opponent muscles on the MJX finger (sims.grasp).

References are independent of MJX: the analytic inverse of the muscle model
(stiffjax.joint.tensions_for), the finger's geometry (lever 100 cos θ mm),
the static equilibrium of the muscle model against the object's law
(force_channel.predicted_force, a bisection on the law), and the MJX press's
own ground truth.  One batch shape (6 objects, that of tests/sims/test_platforms.py, whose
press program this module shares: conftest.GROUPS) and one run length, so the press program
and the closed loop compile once each.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import joint
from stiffjax.validate import StiffjaxInputError

sims = pytest.importorskip("sims")
from sims import force_channel as FCH  # noqa: E402
from sims import vam_learning as VL  # noqa: E402
from sims.finger_control import MJX_PARAMS  # noqa: E402

N = 6  # tests/sims/test_platforms.py's N: one press program for both
F_T = 5.0


@pytest.fixture(scope="module")
def setup():
    plat = sims.load("finger")
    objs = sims.make_objects(jax.random.PRNGKey(2), N)
    # Map learned on the same N objects: the estimate is (nearly) exact, so the
    # force error isolates the motor side.
    cdF, cdt = sims.learning_curves(plat, objs, max_force=10.0, points=32)
    tmap = sj.learn_map(cdF, cdt)
    vam, res, used = VL.learn_vam_mjx(plat, jax.random.PRNGKey(0), 12, batch=N)
    channel = FCH.identify_force_channel(
        plat, batch=N, k_obj=(0.5, 1.0, 2.0, 4.0), commands=((0.2, 0.12), (0.5, 0.12))
    )
    out = {
        K: sims.grasp_mjx(plat, tmap, vam, objs, F_T, K, channel=channel, batch=N)
        for K in (0.2, 0.5)
    }
    return dict(
        plat=plat,
        objs=objs,
        tmap=tmap,
        vam=vam,
        res=res,
        used=used,
        channel=channel,
        out=out,
        curves=(cdF, cdt),
    )


def test_vam_learned_on_mjx_is_the_muscle_inverse(setup):
    # A1 = K + θ/(2 θ_s), A2 = K - θ/(2 θ_s): W = [[1, 1/3, 0], [1, -1/3, 0]].
    W = np.asarray(setup["vam"].W)
    ref = np.array([[1.0, 1 / 3, 0.0], [1.0, -1 / 3, 0.0]])
    np.testing.assert_allclose(W, ref, atol=2e-3)
    assert setup["used"] >= 10 and np.all(setup["res"] < 1e-3)


def test_force_channel_identified_is_the_geometric_lever(setup):
    ch = setup["channel"]
    assert abs(ch.c0 - 100.0) < 0.5 and ch.residual < 0.5
    th = np.linspace(0.0, 0.2, 5)
    np.testing.assert_allclose(FCH.lever(ch, th), 100 * np.cos(th), rtol=5e-3)


@pytest.mark.parametrize("K", [0.2, 0.5])
def test_reaches_target_force_without_overshoot(setup, K):
    o = setup["out"][K]
    assert np.all(o.status == 0)
    # Stated tolerance: 3 % of F_T on objects the map knows.
    assert np.all(o.rel_error < 0.03), o.force
    # "Without any oscillations": no overshoot beyond the float32 jitter (0.5 %).
    assert np.all(o.overshoot_F < 5e-3) and np.all(o.overshoot_theta < 5e-3)
    assert np.all(o.settle_time < 0.6) and np.all(o.settle_time > 0.05)
    # The tensions follow GO monotonically from (K, K) to the target, position from their
    # difference.
    np.testing.assert_allclose(o.A_start, K, atol=2e-3)
    assert np.all(np.diff(o.A1, axis=1) >= -1e-6) and np.all(np.diff(o.A2, axis=1) <= 1e-6)
    np.testing.assert_allclose(o.A1 + o.A2, 2 * K, atol=3e-3)
    # MJX settles where the muscle model's static equilibrium says (independent bisection).
    pred = np.asarray(FCH.predicted_force(MJX_PARAMS, setup["objs"], K, o.theta_cmd))
    np.testing.assert_allclose(o.force + setup["plat"].contact_force, pred, rtol=1e-2)


def test_estimate_matches_mjx_ground_truth(setup):
    truth, ok = sims.ground_truth(setup["plat"], setup["objs"], F_T, refine=0)
    assert ok.all()
    np.testing.assert_allclose(setup["out"][0.2].dtheta_T, truth, rtol=0.03, atol=0.02)


def test_external_load_lowers_force_as_predicted_less_at_larger_K(setup):
    s = setup
    load = 100.0  # N·mm = 1 N at the fingertip
    drops = {}
    for K in (0.2, 0.5):
        o = sims.grasp_mjx(
            s["plat"],
            s["tmap"],
            s["vam"],
            s["objs"],
            F_T,
            K,
            channel=s["channel"],
            load=load,
            batch=N,
        )
        pred = np.asarray(FCH.predicted_force(MJX_PARAMS, s["objs"], K, o.theta_cmd, load=load))
        np.testing.assert_allclose(o.force + s["plat"].contact_force, pred, rtol=1e-2)
        drop = s["out"][K].force - o.force
        assert np.all(drop > 0.1) and np.all(drop < 1.0 / 0.98)  # at most the load's τ/L
        assert np.all(o.overshoot_F < 5e-3)
        drops[K] = drop
    assert np.all(drops[0.5] < drops[0.2])  # a stiffer joint rejects the load better


def test_bad_inputs_raise(setup):
    s = setup
    args = (s["plat"], s["tmap"], s["vam"], s["objs"])
    for K in (0.0, 1.0, -0.2, 1.5, float("nan")):
        with pytest.raises(StiffjaxInputError, match="co-contraction K"):
            sims.grasp_mjx(*args, F_T, K)
    with pytest.raises(StiffjaxInputError, match="cannot be held"):
        sims.grasp_mjx(*args, 9.0, 0.02)  # muscles saturate at ~3 N at K = 0.02
    with pytest.raises(StiffjaxInputError, match="learned force range"):
        sims.grasp_mjx(*args, 12.0, 0.2)
    with pytest.raises(StiffjaxInputError, match="positive"):
        sims.grasp_mjx(*args, -1.0, 0.2)
    with pytest.raises(ValueError, match="sims.load"):
        sims.grasp_mjx(sims.load("gripper"), *args[1:], F_T, 0.2)


def test_max_force_matches_muscle_limits():
    # θ_c at most 2 θ_s min(K, 1-K); κ(K) = k0 + 2 k1 K; lever 100 mm at θ = 0.
    K = np.array([0.1, 0.2, 0.5, 0.8])
    p = MJX_PARAMS
    ref = 2 * p.theta_span * np.minimum(K, 1 - K) * (p.k0 + 2 * p.k1 * K) / 100.0
    lever = FCH.GEOMETRIC_CHANNEL.c0
    np.testing.assert_allclose(joint.max_force(p, jnp.asarray(K), lever=lever), ref, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(joint.stiffness_at(p, 0.2)), 12000.0)


def test_position_control_sampling_grasp(setup):
    """Position-control samples (Eq. 1 online): the estimate is the estimator's on the samples the
    same press gives through sims.acquire_samples, and the grasp reaches F_T as force control does.
    """
    s = setup
    policy = jax.jit(sj.fit_position_policy, static_argnames="n")(*s["curves"], n=3)
    key = jax.random.PRNGKey(5)
    o = sims.grasp_mjx(
        s["plat"],
        s["tmap"],
        s["vam"],
        s["objs"],
        F_T,
        0.5,
        channel=s["channel"],
        batch=N,
        policy=policy,
        key=key,
        learn_novel=False,  # every object from the map: the estimate on those samples
    )
    sdF, sdt = sims.acquire_samples(
        s["plat"], s["objs"], mode="position", n=3, policy=policy, key=key, batch=N
    )
    assert np.all(np.diff(sdt, axis=1) > 0) and np.all(np.diff(sdF, axis=1) > 0)
    ref = jax.jit(sj.estimate_batch)(s["tmap"], sdF, sdt, np.full(N, F_T, np.float32))
    np.testing.assert_allclose(o.dtheta_T, np.asarray(ref.dtheta), rtol=1e-6)
    assert np.all(o.status == 0)
    assert (
        np.max(o.rel_error) < 0.03
    )  # the force-control grasps' tolerance (on objects the map knows)
    with pytest.raises(StiffjaxInputError, match="PositionPolicy"):
        sims.grasp_mjx(
            s["plat"], s["tmap"], s["vam"], s["objs"], F_T, 0.5, channel=s["channel"], policy="eq1"
        )
    for pol in (None, policy):  # Eq. 5's line needs two samples, whichever control took them
        with pytest.raises(StiffjaxInputError, match="n_samples"):
            sims.grasp_mjx(
                s["plat"],
                s["tmap"],
                s["vam"],
                s["objs"],
                F_T,
                0.5,
                channel=s["channel"],
                policy=pol,
                n_samples=1,
            )


def test_novel_objects_are_pressed_through_added_and_grasped_from_their_press(setup):
    """The paper's rule on MJX: U = 0 finds every object novel; each is pressed through the
    map's range, added, and its Δθ_T read from that press at F_T (checked against a direct
    sims.learning_curves press of the same objects and key); a huge U learns none."""
    s = setup
    key = jax.random.PRNGKey(7)
    args = (s["plat"], s["tmap"], s["vam"], s["objs"], F_T, 0.2)
    every = sims.grasp_mjx(*args, channel=s["channel"], batch=N, key=key, umbral=0.0)
    none = sims.grasp_mjx(*args, channel=s["channel"], batch=N, key=key, umbral=1e9)
    n0 = int(s["tmap"].size)
    assert np.all(every.learned) and not np.any(none.learned)
    np.testing.assert_array_equal(every.presses, 2)
    np.testing.assert_array_equal(none.presses, 1)
    np.testing.assert_array_equal(every.map_size, n0 + 1 + np.arange(N))
    assert int(every.tmap.size) == n0 + N and int(none.tmap.size) == n0
    top = float(s["tmap"].row_dF[-1])
    cdF, cdt = sims.learning_curves(
        s["plat"], s["objs"], max_force=top, points=32, key=jax.random.fold_in(key, 1), batch=N
    )
    rows = np.asarray(s["tmap"].row_dF)
    for i in range(N):  # the object's own press, on the map's rows, read at F_T
        col = np.interp(rows, np.r_[0.0, np.maximum.accumulate(cdF[i])], np.r_[0.0, cdt[i]])
        np.testing.assert_allclose(every.dtheta_T[i], np.interp(F_T, rows, col), rtol=1e-4)
    assert np.all(every.status == 0) and np.all(every.rel_error < 0.03)
    summary = sj.grasp_metrics.summarize(every)
    assert summary["learned_fraction"] == 1.0 and summary["presses_per_object"] == 2.0


def test_online_eq7_learns_an_external_load(setup):
    """A 100 N·mm load the VAM never saw costs ~10 % of F_T; Eq. 7 on one round of grasps' own (θ,
    F) readings brings the next round back within the no-load tolerance (prototype: 10-17 % -> < 1
    %)."""
    s = setup
    args = (s["plat"], s["tmap"])
    kw = dict(channel=s["channel"], batch=N, load=100.0)
    first = sims.grasp_mjx(*args, s["vam"], s["objs"], F_T, 0.2, **kw)
    assert np.all(first.status == 0) and np.min(first.rel_error) > 0.05
    vam, used = VL.adapt_vam_mjx(s["plat"], s["vam"], first, channel=s["channel"])
    assert used == N and int(vam.status) == 0
    second = sims.grasp_mjx(*args, vam, s["objs"], F_T, 0.2, **kw)
    assert np.all(second.status == 0) and np.max(second.rel_error) < 0.03
    # the pairs are the ones the grasps produced: adapting on settled no-load grasps barely moves W
    again, _ = VL.adapt_vam_mjx(s["plat"], s["vam"], s["out"][0.2], channel=s["channel"])
    assert np.max(np.abs(np.asarray(again.W) - np.asarray(s["vam"].W))) < 0.2 * np.max(
        np.abs(np.asarray(vam.W) - np.asarray(s["vam"].W))
    )
    with pytest.raises(StiffjaxInputError, match="diverges"):
        VL.adapt_vam_mjx(s["plat"], s["vam"], first, channel=s["channel"], lr=5.0)


def test_closed_loop_sweep_adapts_online_and_resumes(tmp_path, monkeypatch):
    """sweeps.grasp_study: round 1 grasps with the VAM adapted on round 0's (the load's error
    shrinks), and a rerun into the same folder recomputes nothing and writes the same CSV."""
    import json
    import os

    from sweeps import grasp_study

    out = tmp_path / "cl"
    argv = ["--objects", str(N), "--Ks", "0.5", "--erg", "12", "--train", "4", "--out", str(out)]
    rows = grasp_study.run(grasp_study.build_parser().parse_args(argv))
    by = {(r["load_Nmm"], r["adapt_round"]): r for r in rows}
    assert sorted(by) == [(0.0, 0), (0.0, 1), (100.0, 0), (100.0, 1)]
    assert by[(100.0, 0)]["median_err_pct"] > 5.0
    assert by[(100.0, 1)]["median_err_pct"] < by[(100.0, 0)]["median_err_pct"] / 5
    u = out / "units"
    saved = {p: os.stat(u / p).st_mtime_ns for p in os.listdir(u) if p.endswith(".npz")}
    csv = (out / "closed_loop.csv").read_text()
    grasp_study.run(grasp_study.build_parser().parse_args(argv))
    assert saved and {p: os.stat(u / p).st_mtime_ns for p in saved} == saved
    assert (out / "closed_loop.csv").read_text() == csv
    with pytest.raises(SystemExit, match="--samples"):
        grasp_study.run(
            grasp_study.build_parser().parse_args(
                [*argv, "--mode", "position", "--samples", "1", "--fresh"]
            )
        )
    cfg = json.loads((out / "config.json").read_text())
    assert np.asarray(cfg["vam_W"]).shape == (2, 3) and cfg["force_channel"]["c0"] > 90
    # a folder of other options is refused before anything is learned on MJX
    calls = []
    monkeypatch.setattr(VL, "learn_vam_mjx", lambda *a, **k: calls.append(1))
    with pytest.raises(SystemExit, match="other options"):
        grasp_study.run(grasp_study.build_parser().parse_args([*argv, "--target-force", "4"]))
    assert calls == []


def test_closed_loop_sweep_on_the_analytic_joint(tmp_path):
    """sweeps.grasp_study --platform analytic: stiffjax.grasp's study, no MuJoCo in the loop;
    U = 0 learns every object (two presses each), --no-learn none."""
    import csv

    from sweeps import grasp_study

    base = ["--platform", "analytic", "--objects", "8", "--Ks", "0.3", "--umbral", "0"]
    grasp_study.main([*base, "--out", str(tmp_path / "learn")])
    grasp_study.main([*base, "--no-learn", "--out", str(tmp_path / "keep")])
    rows = {
        k: list(csv.DictReader(open(tmp_path / k / "closed_loop.csv"))) for k in ("learn", "keep")
    }
    assert [float(r["load_Nmm"]) for r in rows["learn"]] == [0.0, 100.0]
    learn, keep = rows["learn"][0], rows["keep"][0]
    assert float(learn["learned_fraction"]) == 1.0 and float(learn["presses_per_object"]) == 2.0
    assert float(keep["learned_fraction"]) == 0.0 and int(keep["map_size"]) == 8
    assert int(learn["map_size"]) == 16
    assert float(learn["median_err_pct"]) < float(keep["median_err_pct"])
    with pytest.raises(SystemExit):
        grasp_study.main([*base, "--adapt-rounds", "1", "--out", str(tmp_path / "x")])


@pytest.mark.parametrize(
    "at_rest, progress, window, end, settled",
    [
        # the last full at-rest window after GO: steps 6..8, read up to 9
        ([0, 1, 1, 1, 0, 1, 1, 1, 1], [1] * 9, 3, 9, True),
        # the last window need not end the run
        ([1, 1, 1, 1, 0, 0], [1] * 6, 2, 4, True),
        # windows that start before GO is done do not count
        ([1, 1, 1, 0, 0, 0], [0, 0, 1, 1, 1, 1], 2, 6, False),
        ([0, 1, 1, 1, 1, 0], [0, 0, 1, 1, 1, 1], 2, 5, True),
        # never at rest: the run's end, not settled
        ([0] * 5, [1] * 5, 2, 5, False),
    ],
)
def test_settled_window_is_the_last_at_rest_window_after_go(
    at_rest, progress, window, end, settled
):
    """sims.grasp.settled_window on hand-worked runs, beside an object never at rest."""
    from sims.grasp import settled_window

    r = np.asarray([at_rest, [0] * len(at_rest)], bool)
    e, s = settled_window(r, np.asarray(progress, float), window)
    assert e.tolist() == [end, len(at_rest)]
    assert s.tolist() == [settled, False]
