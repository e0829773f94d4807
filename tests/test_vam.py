"""The VAM (stiffjax.vam): least squares against NumPy, the ERG on the joint, Eq. 7 against a
hand computation and optax, re-convergence after a plant change, bad input."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from stiffjax import joint, pipeline
from stiffjax import vam as VM
from stiffjax.status import Status
from stiffjax.validate import StiffjaxInputError

PARAMS = joint.JointParams()


def _numpy_lstsq(s, r):
    X = np.concatenate([np.asarray(s, np.float64), np.ones((len(s), 1))], axis=1)
    return np.linalg.lstsq(X, np.asarray(r, np.float64), rcond=None)[0].T


def test_lstsq_recovers_linear_map_exactly():
    key = jax.random.PRNGKey(0)
    W_true = np.array([[0.7, -1.3, 0.25], [0.2, 0.9, -0.4]], np.float32)
    s = jax.random.uniform(key, (200, 2), minval=-1, maxval=1)
    r = np.asarray(s) @ W_true[:, :2].T + W_true[:, 2]
    vam = VM.vam_fit(s, r)
    np.testing.assert_allclose(vam.W, W_true, atol=2e-5)
    assert float(jnp.max(VM.vam_residual(vam, s, r))) < 1e-5
    # vam_apply vmaps and matches the batch form.
    np.testing.assert_allclose(
        jax.vmap(lambda x: VM.vam_apply(vam, x))(s), VM.vam_apply(vam, s), atol=1e-6
    )


def test_lstsq_with_noise_reaches_noise_level():
    k1, k2 = jax.random.split(jax.random.PRNGKey(1))
    W_true = np.array([[0.7, -1.3, 0.25], [0.2, 0.9, -0.4]], np.float32)
    n, sigma = 2000, 0.05
    s = jax.random.uniform(k1, (n, 2), minval=-1, maxval=1)
    r = (
        np.asarray(s) @ W_true[:, :2].T
        + W_true[:, 2]
        + sigma * np.asarray(jax.random.normal(k2, (n, 2)))
    )
    vam = VM.vam_fit(s, r)
    np.testing.assert_allclose(vam.W, _numpy_lstsq(s, r), atol=1e-4)  # independent reference
    res = np.asarray(VM.vam_residual(vam, s, r))
    np.testing.assert_allclose(res, sigma, rtol=0.1)
    # Weight error at the estimation-noise level: sigma / sqrt(n var(s)) ~ 2e-3.
    assert np.max(np.abs(np.asarray(vam.W) - W_true)) < 5 * sigma / np.sqrt(n / 3)


def test_erg_on_joint_learns_the_opponent_map():
    s, r = VM.erg_sample(jax.random.PRNGKey(2), 128, lambda A: joint.equilibrium(PARAMS, A))
    A = np.asarray(r)
    assert A.min() >= 0 and A.max() <= 1
    np.testing.assert_allclose(s[:, 0], A.mean(1), atol=1e-6)  # K = mean tension
    vam = VM.vam_fit(s, r)
    ts = PARAMS.theta_span
    np.testing.assert_allclose(vam.W, [[1, 1 / (2 * ts), 0], [1, -1 / (2 * ts), 0]], atol=1e-4)
    # The learned map is the plant's exact inverse.
    K, th = jnp.array([0.2, 0.5, 0.7]), jnp.array([0.1, -0.3, 0.4])
    np.testing.assert_allclose(
        VM.vam_apply(vam, jnp.stack([K, th], -1)), joint.tensions_for(PARAMS, K, th), atol=1e-4
    )
    # With a noisy position readout the fit residual is the noise mapped to tensions.
    s2, r2 = VM.erg_sample(
        jax.random.PRNGKey(3), 2000, lambda A: joint.equilibrium(PARAMS, A), noise_std=0.01
    )
    res = np.asarray(VM.vam_residual(VM.vam_fit(s2, r2), s2, r2))
    assert np.all(res < 0.01 / (2 * ts) * 1.2) and np.all(res > 0.01 / (2 * ts) * 0.7)


def test_eq7_step_matches_hand_computation_and_optax():
    rng = np.random.default_rng(0)
    W0 = rng.normal(size=(2, 3)).astype(np.float32)
    s1, r1 = np.array([0.3, -0.5], np.float32), np.array([0.1, 0.9], np.float32)
    lr = 0.2
    st = np.append(s1, 1.0)
    expected = W0 + lr * np.outer(r1 - W0 @ st, st)  # Eq. 7, one Euler step
    v = VM.vam_step(VM.vam_from_weights(W0), s1, r1, lr)
    np.testing.assert_allclose(v.W, expected, atol=1e-6)
    # Same sequence of single and batch steps through optax.sgd on the squared error.
    S = rng.uniform(-1, 1, size=(30, 4, 2)).astype(np.float32)
    R = rng.uniform(0, 1, size=(30, 4, 2)).astype(np.float32)
    opt = VM.vam_optax(lr)
    va, vb = VM.vam_from_weights(W0), VM.vam_from_weights(W0)
    ostate = opt.init(vb.W)
    eq7 = jax.jit(VM.vam_step_unchecked)
    via_optax = jax.jit(functools.partial(VM.vam_step_optax, opt=opt))
    for k in range(30):
        s_k, r_k = (S[k, 0], R[k, 0]) if k % 2 else (S[k], R[k])
        va = eq7(va, s_k, r_k, lr)
        vb, ostate = via_optax(vb, opt_state=ostate, s=s_k, r=r_k)
    np.testing.assert_allclose(va.W, vb.W, atol=1e-5)
    assert int(va.status) == 0 and int(vb.status) == 0
    # vam_adapt (scan) is the same loop.
    vc = VM.vam_adapt(VM.vam_from_weights(W0), S[:, 0], R[:, 0], lr)
    vd = VM.vam_from_weights(W0)
    for k in range(30):
        vd = eq7(vd, S[k, 0], R[k, 0], lr)
    np.testing.assert_allclose(vc.W, vd.W, atol=1e-5)


def _reach_error(vam, plant_params, load=0.0, K=0.3):
    th = jnp.linspace(-0.3, 0.3, 7)
    A = VM.vam_apply(vam, jnp.stack([jnp.full_like(th, K), th], -1))
    return float(jnp.max(jnp.abs(joint.equilibrium(plant_params, A, load) - th)))


def test_eq7_reconverges_after_muscle_gain_change():
    vam = pipeline.learn_vam(jax.random.PRNGKey(4))
    weak = joint.with_gains(PARAMS, gain1=0.6)  # the agonist loses 40 % of its force
    before = _reach_error(vam, weak)
    s, r = VM.erg_sample(jax.random.PRNGKey(5), 1500, lambda A: joint.equilibrium(weak, A))
    adapted = VM.vam_adapt(vam, s, r, 0.3)
    # Weights converge to the new plant's exact inverse (affine again).
    Kg, thg = jnp.meshgrid(jnp.linspace(0.1, 0.9, 5), jnp.linspace(-0.5, 0.5, 5))
    sg = jnp.stack([Kg.ravel(), thg.ravel()], -1)
    ref = joint.tensions_for(weak, sg[:, 0], sg[:, 1])
    err0 = float(jnp.max(jnp.abs(VM.vam_apply(vam, sg) - ref)))
    err1 = float(jnp.max(jnp.abs(VM.vam_apply(adapted, sg) - ref)))
    assert err0 > 0.05 and err1 < 2e-3 * err0 / 0.05
    after = _reach_error(adapted, weak)
    assert before > 0.05 and after < before / 50
    assert int(adapted.status) == 0


def test_eq7_reconverges_under_external_load():
    vam = pipeline.learn_vam(jax.random.PRNGKey(4))
    load = 150.0  # N·mm, 3 N at the fingertip
    before = _reach_error(vam, PARAMS, load)
    s, r = VM.erg_sample(
        jax.random.PRNGKey(6),
        1500,
        lambda A: joint.equilibrium(PARAMS, A, load),
        K_range=(0.25, 0.35),
    )
    after = _reach_error(VM.vam_adapt(vam, s, r, 0.3), PARAMS, load)
    assert before > 0.02 and after < before / 10


def test_diverging_learning_rate_raises_or_flags():
    vam = VM.vam_from_weights(np.zeros((2, 3)))
    s, r = jnp.array([1.0, 1.5]), jnp.array([0.5, 0.5])  # |s~|^2 = 4.25: lr < 0.47
    with pytest.raises(StiffjaxInputError, match="diverges"):
        VM.vam_step(vam, s, r, 0.6)
    step = jax.jit(VM.vam_step_unchecked)
    v = step(vam, s, r, 0.6)
    assert int(v.status) & Status.VAM_UNSTABLE
    assert np.all(np.isfinite(v.W))
    # Many clamped steps on varying pairs stay finite (Eq. 7 would blow up).
    S = jax.random.uniform(jax.random.PRNGKey(7), (200, 2), minval=-2, maxval=2)
    vv = jax.jit(VM.vam_adapt)(vam, S, S[:, ::-1], 50.0)
    assert np.all(np.isfinite(vv.W)) and int(vv.status) & Status.VAM_UNSTABLE
    # Non-finite pair: skipped and flagged, never NaN weights.
    vn = step(vam, jnp.array([jnp.nan, 1.0]), r, 0.1)
    np.testing.assert_array_equal(vn.W, vam.W)
    assert int(vn.status) & Status.NONFINITE
    with pytest.raises(StiffjaxInputError):
        VM.vam_step(vam, jnp.array([jnp.nan, 1.0]), r, 0.1)
    # Optax path: a diverging step is caught by the finite check too.
    opt = VM.vam_optax(1e30)
    vo, _ = VM.vam_step_optax(
        VM.vam_from_weights(np.ones((2, 3)) * 1e10), opt, opt.init(vam.W), s, r
    )
    assert np.all(np.isfinite(vo.W))


def test_vam_fit_bad_input():
    with pytest.raises(StiffjaxInputError, match="at least"):
        VM.vam_fit(np.ones((2, 2)), np.ones((2, 2)))
    with pytest.raises(StiffjaxInputError, match="rank"):
        VM.vam_fit(np.ones((10, 2)), np.ones((10, 2)))
    with pytest.raises(StiffjaxInputError, match="non-finite"):
        VM.vam_fit(np.full((10, 2), np.nan), np.ones((10, 2)))
    with pytest.raises(StiffjaxInputError, match="K_range"):
        VM.erg_tensions(jax.random.PRNGKey(0), 4, (0.5, 1.5))
