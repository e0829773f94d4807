"""End-to-end tuning of the estimator by gradient (beyond the paper).

The paper fits the position-control polynomial a of Eq. 1 by hand "to get a
minimal number of representative samples" (Fig. 4) and fixes the umbral U
by hand (Fig. 6).  Here the whole acquisition + estimation path

    Eq. 1-2 sampling  ->  column selection  ->  Eqs. 3-6  ->  Δθ_T

is made differentiable and its continuous choices are learned with optax to
minimise the displacement error of the final estimate on training objects.

Parameters learned (:class:`TuneParams`): the Eq. 1 coefficients a_i, the
blind first step Δθ_1, the stiff-object step R_0, the step clip range
``[min_step, max_step]`` and U.  The Eq. 1 normalisation R_max (and so the
switch point R_max / 2) and the Eq. 5 order stay fixed.

The hard path has three discontinuities; the *relaxed* path used for the
training objective replaces each by a smooth surrogate (:class:`Relax`):

* the argmin column selection (j*)  -> a softmin over the active columns:
  weights ``softmax(-SSE_j / (column_temp · n · gap_dθ²))`` mix the per-column
  estimates and decision parameters;
* the novelty decision DP > U (Eq. 4) -> ``p = sigmoid((DP - U_abs) /
  (novelty_temp · gap))``: with probability p the object is pressed through
  the whole range and learned (its own column gives the estimate) at a cost
  ``penalty`` per novel object, which is what trades error against extra
  presses and map size;
* the Eq. 1 branch ``R <= R_max / 2`` -> a sigmoid of width
  ``branch_temp · R_max``; the step clip -> a soft clip of width
  ``clip_temp · (max_step - min_step)`` (the hard clip of
  :func:`stiffjax.next_step` has zero gradient outside the range);
* Eq. 3's signed square root (infinite slope at 0) -> a smoothed one, and
  the sensor's quantisation -> a straight-through rounding.

Temperatures are annealed geometrically during :func:`tune`.  Everything
reported is the *hard* estimator (:func:`stiffjax.estimate_unchecked`,
:func:`stiffjax.next_step`) run with the learned parameters: the relaxations
only shape the gradient.

Everything is pure and jit-able, every random draw comes from an explicit
``jax.random`` key.  Measurements come from the analytic laws of
:mod:`stiffjax.laws` or, for a simulated platform (where reverse mode through
``mjx.step`` is not available), from each training object's pressed curve
interpolated along Δθ (:func:`make_problem` with ``presses``).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from . import laws
from . import validate as V
from .estimator import estimate_unchecked
from .polynomial import polyfit, polyval
from .sampling import next_step, slope
from .sensor import IDEAL, SensorModel, read_force
from .topomap import read_cell, read_rows, resample_curve, validate_map
from .types import PositionPolicy, TopoMap

Array = jax.Array


# ----------------------------------------------------------------- pytrees
class Relax(NamedTuple):
    """Temperatures of the smooth relaxations (all dimensionless, > 0).

    Attributes:
      column_temp: softmin over columns; SSE is divided by
        ``column_temp · n · gap_dθ²`` (``tmap.gap_dtheta``, the mean
        displacement gap between consecutive learned curves).
      novelty_temp: sigmoid width of DP > U_abs, in units of ``tmap.gap``
        (the U = 100 % displacement of Fig. 5).
      branch_temp: sigmoid width of Eq. 1's switch at R = R_max / 2, in
        units of R_max.
      clip_temp: soft-clip width as a fraction of ``max_step - min_step``.
      sqrt_eps: smoothing of Eq. 3's signed square root near 0, as a
        fraction of ``tmap.gap`` (``Δθ² - Z²`` is softened on the scale
        ``(sqrt_eps · gap)²``).
    """

    column_temp: float = 0.05
    novelty_temp: float = 0.1
    branch_temp: float = 0.02
    clip_temp: float = 0.02
    sqrt_eps: float = 0.02


class TuneParams(NamedTuple):
    """The continuous choices learned by :func:`tune` (positives in log form).

    Attributes:
      coeffs: ``[degree + 1]`` Eq. 1 coefficients a_i in ``R / R_max``,
        lowest power first (as :class:`~stiffjax.PositionPolicy`).
      log_first_step: log Δθ_1, the blind first increment.
      log_r0: log R_0, the step for slopes above R_max / 2.
      log_min_step, log_max_step: log of the step clip range.
      log_umbral: log U, U in percent of the umbral unit (Fig. 5).
    """

    coeffs: Array
    log_first_step: Array
    log_r0: Array
    log_min_step: Array
    log_max_step: Array
    log_umbral: Array


class TuneProblem(NamedTuple):
    """Training objects of the tuning objective (fixed during :func:`tune`).

    Attributes:
      tmap: the learned map the objects are estimated against (static: the
        objective treats objects independently, the map does not grow).
      objs: ``[N]`` :class:`stiffjax.laws.Objects` pressed in analytic mode.
      target_dF: ``[N]`` target force increments ΔF_T.
      truth: ``[N]`` true Δθ at ΔF_T.
      own_dtheta: ``[N]`` the estimate an object gets once it is novel and
        learned: its own pressed curve read at ΔF_T (Eq. 4, "add the
        force-position characteristics of this object").
      r_max: R_max of Eq. 1 (fixed normalisation of the slope).
      press_dF, press_dtheta: ``None`` (measure with the analytic law) or
        ``[N, points]`` pressed curves interpolated along Δθ (a simulated
        platform measured once, forward only).
    """

    tmap: TopoMap
    objs: laws.Objects
    target_dF: Array
    truth: Array
    own_dtheta: Array
    r_max: Array
    press_dF: Array | None = None
    press_dtheta: Array | None = None


class RelaxedEstimate(NamedTuple):
    """Output of :func:`relaxed_estimate` (one object).

    Attributes:
      dtheta: softmin-weighted Δθ_T of the per-column Eq. 6 estimates.
      dp: softmin-weighted DP (Eq. 4).
      p_novel: sigmoid relaxation of DP > U_abs.
      weights: ``[capacity]`` softmin column weights (zero when inactive).
    """

    dtheta: Array
    dp: Array
    p_novel: Array
    weights: Array


class TuneResult(NamedTuple):
    """Output of :func:`tune`.

    Attributes:
      params: the learned :class:`TuneParams`.
      loss: ``[steps]`` relaxed objective before each update.
      grad_norm: ``[steps]`` global gradient norm at each update.
    """

    params: TuneParams
    loss: Array
    grad_norm: Array


# ----------------------------------------------------------------- checks
def check_relax(relax: Relax):
    """Raise :class:`~stiffjax.StiffjaxInputError` unless every temperature is > 0 (eager)."""
    if not isinstance(relax, Relax):
        V.fail(f"relax must be a stiffjax.tune.Relax, got {type(relax).__name__}.")
    for name, v in relax._asdict().items():
        if V.is_concrete(v):
            v = np.asarray(v)
            if not np.all(np.isfinite(v)) or np.any(v <= 0):
                V.fail(
                    f"Relax.{name} must be a finite temperature > 0, got {v!r}: a zero temperature "
                    "is the hard, non-differentiable estimator (evaluate it with hard_objective)."
                )


def _check_common(n, order, penalty):
    if int(n) != n or n < 2:
        V.fail(f"position-control sampling needs an integer n >= 2 samples, got {n!r}.")
    if not 1 <= order <= n:
        V.fail(f"Eq. 5 order {order} must be between 1 and the number of samples ({n}).")
    if V.is_concrete(penalty):
        V.check_scalar_range("penalty (per novel object)", penalty, lo=0.0)


# ------------------------------------------------------- params <-> policy
def params_from_policy(policy: PositionPolicy, umbral) -> TuneParams:
    """The hand-fitted ("paper") starting point: an Eq. 1 policy and a U in percent."""
    if V.is_concrete(umbral):
        V.check_scalar_range("umbral (percent)", umbral, lo=0.0, lo_open=True)
    for name in ("first_step", "r0", "min_step", "max_step"):
        v = getattr(policy, name)
        if V.is_concrete(v) and not float(v) > 0:
            V.fail(f"policy.{name} must be > 0 to be tuned in log form, got {float(v)!r}.")
    f = jnp.float32 if policy.coeffs.dtype != jnp.float64 else jnp.float64
    log = lambda x: jnp.log(jnp.asarray(x, f))
    return TuneParams(
        coeffs=jnp.asarray(policy.coeffs, f),
        log_first_step=log(policy.first_step),
        log_r0=log(policy.r0),
        log_min_step=log(policy.min_step),
        log_max_step=log(policy.max_step),
        log_umbral=log(umbral),
    )


def policy_from_params(params: TuneParams, r_max) -> PositionPolicy:
    """The hard Eq. 1 policy (for :func:`stiffjax.sample_position`) of some parameters."""
    lo, hi = jnp.exp(params.log_min_step), jnp.exp(params.log_max_step)
    # The clip range is learned as two free numbers: keep it ordered.
    return PositionPolicy(
        coeffs=params.coeffs,
        r_max=jnp.asarray(r_max, params.coeffs.dtype),
        r0=jnp.exp(params.log_r0),
        first_step=jnp.exp(params.log_first_step),
        min_step=jnp.minimum(lo, hi),
        max_step=jnp.maximum(lo, hi),
    )


def umbral_of(params: TuneParams):
    """U in percent."""
    return jnp.exp(params.log_umbral)


# ------------------------------------------------------------ relaxations
def soft_clip(x, lo, hi, width):
    """A smooth ``clip(x, lo, hi)`` with rounded corners of size ``width``.

    Built from ``squareplus(u) = (u + sqrt(u² + 4)) / 2`` instead of softplus:
    its slope decays like ``1 / u²`` rather than ``e^{-u}``, so a step pushed
    far past the clip range still gets a usable gradient (a softplus corner
    underflows to exactly 0 in float32 a few dozen widths out).  Inside the
    range, at distance d from a bound, it differs from ``x`` by about
    ``width² / d``; at a bound by ``width``.
    """
    y = lo + width * jax.nn.squareplus((x - lo) / width)
    return hi - width * jax.nn.squareplus((hi - y) / width)


def relaxed_next_step(policy: PositionPolicy, dF, dtheta, relax: Relax):
    """Smooth Eq. 1: sigmoid switch at R_max / 2 and a soft clip (cf.
    :func:`stiffjax.next_step`)."""
    r = slope(dF, dtheta)
    poly = polyval(policy.coeffs, r / policy.r_max)
    w = jax.nn.sigmoid((r - policy.r_max / 2) / (relax.branch_temp * policy.r_max))
    step = (1.0 - w) * poly + w * policy.r0
    width = relax.clip_temp * (policy.max_step - policy.min_step)
    return soft_clip(step, policy.min_step, policy.max_step, width)


def relaxed_read_force(sensor: SensorModel, key, force):
    """:func:`stiffjax.read_force` with straight-through quantisation.

    Same forward value (noise, rounding to the resolution, saturation), but
    the rounding passes the gradient through unchanged instead of zeroing it.
    """
    force = jnp.asarray(force)
    noisy = force + sensor.noise_std * jax.random.normal(key, force.shape, force.dtype)
    res = jnp.asarray(sensor.resolution, force.dtype)
    q = jnp.where(res > 0, jnp.round(noisy / jnp.where(res > 0, res, 1.0)) * res, noisy)
    q = noisy + jax.lax.stop_gradient(q - noisy)
    return jnp.clip(q, 0.0, sensor.saturation)


def relaxed_sample_position(policy: PositionPolicy, measure, n: int, key, relax: Relax):
    """:func:`stiffjax.sample_position` with :func:`relaxed_next_step` (same key use).

    Returns:
      ``(samples_dF [n], samples_dtheta [n])``.
    """
    keys = jax.random.split(key, n)

    def body(dtheta, k):
        dF = measure(k, dtheta)
        return dtheta + relaxed_next_step(policy, dF, dtheta, relax), (dF, dtheta)

    _, (dF, dth) = jax.lax.scan(body, jnp.asarray(policy.first_step, policy.coeffs.dtype), keys)
    return dF, dth


def smooth_signed_error(dtheta, z, eps):
    """Eq. 3 with a smooth signed square root: ``d / (d² + eps²)^{1/4}``, ``d = Δθ² - Z²``.

    Equals ``sign(d) sqrt|d|`` (:func:`stiffjax.signed_error`) for
    ``|d| >> eps`` and has a finite slope at d = 0.
    """
    d = (dtheta - z) * (dtheta + z)
    return d * jax.lax.rsqrt(jnp.sqrt(d * d + eps * eps))


def relaxed_estimate(
    tmap: TopoMap, samples_dF, samples_dtheta, target_dF, umbral, relax: Relax, *, order: int = 2
) -> RelaxedEstimate:
    """Smooth Eqs. 3-6 for one object (the "training" umbral norm).

    Every active column j gives its own estimate Δθ_T,j and DP_j (what the
    hard estimator computes for j = j*); a softmin of the column-selection
    SSE mixes them.  As the temperatures go to 0 this is
    :func:`stiffjax.estimate_unchecked`.

    Args:
      tmap: the map.
      samples_dF, samples_dtheta: ``[n]`` initial samples.
      target_dF: ΔF_T.
      umbral: U in percent (may be traced: it is learned).
      relax: the temperatures.
      order: Eq. 5's number of coefficients (static).

    Returns:
      A :class:`RelaxedEstimate`.
    """
    dtype = tmap.z.dtype
    s_dF = jnp.asarray(samples_dF, dtype)
    s_dt = jnp.asarray(samples_dtheta, dtype)
    t_dF = jnp.asarray(target_dF, dtype)
    n = s_dF.shape[0]
    zs = read_rows(tmap, s_dF)  # [n, C]
    sse = jnp.sum((s_dt[:, None] - zs) ** 2, axis=0)
    logits = -sse / (relax.column_temp * n * tmap.gap_dtheta**2)
    logits = jnp.where(tmap.active, logits, -jnp.inf)
    w = jax.nn.softmax(logits)
    w = jnp.where(tmap.active, w, 0.0)
    eps = (relax.sqrt_eps * tmap.gap) ** 2
    err = smooth_signed_error(s_dt[:, None], zs, eps)  # [n, C]
    dp_j = jnp.max(jnp.abs(err), axis=0)
    coef = jax.vmap(lambda e: polyfit(s_dF, e, order), in_axes=1)(err)  # [C, order]
    err_t = jax.vmap(polyval, in_axes=(0, None))(coef, t_dF)
    z_t = read_rows(tmap, t_dF)  # [C]
    # Eq. 6 with a floor under the square root (its slope is infinite at 0).
    x = jnp.sign(err_t) * err_t**2 + z_t**2
    dth_j = jnp.sqrt(jnp.maximum(x, eps * 1e-4))
    dth = jnp.sum(jnp.where(tmap.active, w * dth_j, 0.0))
    dp = jnp.sum(jnp.where(tmap.active, w * dp_j, 0.0))
    u_abs = jnp.asarray(umbral, dtype) / 100.0 * tmap.gap
    p = jax.nn.sigmoid((dp - u_abs) / (relax.novelty_temp * tmap.gap))
    return RelaxedEstimate(dtheta=dth, dp=dp, p_novel=p, weights=w)


# ---------------------------------------------------------------- problem
def _press_interp(press_dF, press_dtheta, dtheta):
    """Force of a pressed curve at ``dtheta`` (from (0, 0); last segment extended)."""
    xp = jnp.concatenate([jnp.zeros(1, press_dtheta.dtype), press_dtheta])
    fp = jnp.concatenate([jnp.zeros(1, press_dF.dtype), jax.lax.cummax(press_dF)])
    f = jnp.interp(dtheta, xp, fp)
    dx = xp[-1] - xp[-2]
    s = (fp[-1] - fp[-2]) / jnp.where(dx > 0, dx, 1.0)
    return jnp.where(dtheta > xp[-1], fp[-1] + s * (dtheta - xp[-1]), f)


def _true_force(problem: TuneProblem, i_obj, dtheta):
    if problem.press_dF is None:
        obj = jax.tree_util.tree_map(lambda x: x[i_obj], problem.objs)
        return laws.force(obj, dtheta)
    return _press_interp(problem.press_dF[i_obj], problem.press_dtheta[i_obj], dtheta)


def make_problem(
    tmap: TopoMap,
    objs: laws.Objects,
    target_dF,
    r_max,
    *,
    sensor: SensorModel = IDEAL,
    points: int = 32,
    key=None,
    presses=None,
    truth=None,
) -> TuneProblem:
    """Assemble a :class:`TuneProblem` (eager).

    Args:
      tmap: the learned map.
      objs: ``[N]`` training objects (analytic laws).
      target_dF: ``[N]`` targets ΔF_T (> 0).
      r_max: R_max of the hand-fitted policy.
      sensor: sensor of the learning press that a novel object gets.
      points: points of that press.
      key: ``jax.random`` key of that press's noise.
      presses: optional ``(press_dF, press_dtheta)`` ``[N, points]``: measure
        through these curves (a simulated platform) instead of the laws; they
        are then also the novel objects' learning presses.
      truth: optional ``[N]`` ground truth (default: the law's inverse).

    Returns:
      The problem.
    """
    validate_map(tmap)
    target_dF = jnp.asarray(target_dF, tmap.z.dtype)
    n_obj = int(np.shape(objs.family)[0])
    if np.shape(target_dF) != (n_obj,):
        V.fail(f"target_dF must have shape [objects] = ({n_obj},), got {np.shape(target_dF)}.")
    if V.is_concrete(target_dF) and (
        not np.all(np.isfinite(target_dF)) or np.any(np.asarray(target_dF) <= 0)
    ):
        V.fail("target_dF must be positive and finite for every training object.")
    key = jax.random.PRNGKey(0) if key is None else key
    if presses is not None:
        presses = tuple(jnp.asarray(p, tmap.z.dtype) for p in presses)
        if (
            len(presses) != 2
            or np.shape(presses[0]) != np.shape(presses[1])
            or np.ndim(presses[0]) != 2
            or np.shape(presses[0])[0] != n_obj
        ):
            V.fail(
                f"presses must be two [objects, points] arrays for {n_obj} objects, got shapes "
                f"{[np.shape(p) for p in presses]}."
            )
    if truth is not None:
        truth = jnp.asarray(truth, tmap.z.dtype)
        if np.shape(truth) != (n_obj,):
            V.fail(f"truth must have shape ({n_obj},), got {np.shape(truth)}.")
    # One compiled program (eager op-by-op dispatch would compile dozens).
    return _problem_core(
        tmap,
        objs,
        target_dF,
        jnp.asarray(r_max, tmap.z.dtype),
        sensor,
        int(points),
        key,
        presses,
        truth,
    )


@functools.partial(jax.jit, static_argnums=(4, 5))
def _problem_core(tmap, objs, target_dF, r_max, sensor, points, key, presses, truth):
    if presses is None:
        cdF, cdt = laws.learning_curves(objs, tmap.row_dF[-1], points, sensor=sensor, key=key)
        press_dF = press_dt = None
    else:
        cdF, cdt = presses
        press_dF, press_dt = presses
    cols, _ = jax.vmap(resample_curve, in_axes=(0, 0, None))(cdF, cdt, tmap.row_dF)
    own = jax.vmap(lambda c, t: read_cell(tmap._replace(z=c[:, None]), t, 0))(
        cols.astype(tmap.z.dtype), target_dF
    )
    truth = laws.ground_truth(objs, target_dF).astype(tmap.z.dtype) if truth is None else truth
    return TuneProblem(
        tmap=tmap,
        objs=objs,
        target_dF=target_dF,
        truth=truth,
        own_dtheta=own,
        r_max=r_max,
        press_dF=press_dF,
        press_dtheta=press_dt,
    )


# ------------------------------------------------------------- objectives
def _smooth_abs(x, delta=1e-4):
    return jnp.sqrt(x * x + delta * delta)


class ObjectiveParts(NamedTuple):
    """Per-object terms of the objectives (``[N]`` each).

    Attributes:
      error: relative |Δθ_T - truth| / truth of the interpolated estimate.
      p_novel: novelty (probability in the relaxed objective, 0/1 in the hard).
      final_error: error after the novelty decision (own column if novel).
      overpress: how far the largest sample's ΔF goes past the learned
        range, as a fraction of it (0 inside).
      samples_dF: ``[N, n]`` the samples' force increments.
    """

    error: Array
    p_novel: Array
    final_error: Array
    overpress: Array
    samples_dF: Array


def _combine(parts: ObjectiveParts, own_err, penalty, range_penalty):
    cost = (1.0 - parts.p_novel) * parts.error + parts.p_novel * (own_err + penalty)
    return jnp.mean(cost) + range_penalty * jnp.mean(parts.overpress**2)


def relaxed_objective(
    params: TuneParams,
    problem: TuneProblem,
    key,
    relax: Relax = Relax(),
    *,
    n: int = 3,
    order: int = 2,
    penalty=0.05,
    range_penalty=1.0,
    sensor: SensorModel = IDEAL,
):
    """The smooth training objective and its parts.

    Per object: ``(1 - p) · e + p · (e_own + penalty)``: the relative
    displacement error e of the interpolated estimate if the object is
    judged known, or the error of its own learned column plus the cost of
    the extra full press (and map column) if novel.  ``penalty`` is that
    cost in units of relative error: the exchange rate between error and
    map growth.  A squared hinge (``range_penalty``) keeps the samples inside
    the learned force range (beyond it the map is extrapolated).

    Args:
      params: the parameters being learned.
      problem: the training objects.
      key: ``jax.random`` key of the sensor noise (per object
        ``fold_in(key, i)``, as :func:`stiffjax.laws.position_samples`).
      relax: temperatures.
      n: samples per object (static).
      order: Eq. 5 order (static).
      penalty: cost per novel object.
      range_penalty: weight of the over-range hinge.
      sensor: the sensor model (quantisation passes gradients straight through).

    Returns:
      ``(loss, ObjectiveParts)``.
    """
    policy = policy_from_params(params, problem.r_max)
    u = umbral_of(params)
    keys = laws.object_keys(key, problem.target_dF.shape[0])
    top = problem.tmap.row_dF[-1]

    def one(i, k, t_dF):
        measure = lambda kk, d: relaxed_read_force(sensor, kk, _true_force(problem, i, d))
        s_dF, s_dt = relaxed_sample_position(policy, measure, n, k, relax)
        est = relaxed_estimate(problem.tmap, s_dF, s_dt, t_dF, u, relax, order=order)
        return est, s_dF

    est, s_dF = jax.vmap(one)(jnp.arange(problem.target_dF.shape[0]), keys, problem.target_dF)
    e = _smooth_abs(est.dtheta - problem.truth) / problem.truth
    own = jnp.abs(problem.own_dtheta - problem.truth) / problem.truth
    over = jax.nn.relu(jnp.max(s_dF, axis=1) / top - 1.0)
    parts = ObjectiveParts(
        error=e,
        p_novel=est.p_novel,
        final_error=(1 - est.p_novel) * e + est.p_novel * own,
        overpress=over,
        samples_dF=s_dF,
    )
    return _combine(parts, own, penalty, range_penalty), parts


def hard_objective(
    params: TuneParams,
    problem: TuneProblem,
    key,
    *,
    n: int = 3,
    order: int = 2,
    penalty=0.05,
    range_penalty=1.0,
    sensor: SensorModel = IDEAL,
):
    """The same objective with the hard estimator (what is reported).

    Sampling by :func:`stiffjax.sample_position` with :func:`stiffjax.next_step`
    (via the policy of :func:`policy_from_params`), estimation by
    :func:`stiffjax.estimate_unchecked` (argmin column, DP > U), the real
    sensor model.  Not differentiable in the parameters.

    Returns:
      ``(loss, ObjectiveParts)`` with 0/1 ``p_novel``.
    """
    policy = policy_from_params(params, problem.r_max)
    u = umbral_of(params)
    keys = laws.object_keys(key, problem.target_dF.shape[0])
    top = problem.tmap.row_dF[-1]

    def one(i, k, t_dF):
        def body(dtheta, kk):
            dF = read_force(sensor, kk, _true_force(problem, i, dtheta))
            return dtheta + next_step(policy, dF, dtheta), (dF, dtheta)

        _, (s_dF, s_dt) = jax.lax.scan(body, policy.first_step, jax.random.split(k, n))
        est = estimate_unchecked(problem.tmap, s_dF, s_dt, t_dF, u, order=order)
        return est, s_dF

    est, s_dF = jax.vmap(one)(jnp.arange(problem.target_dF.shape[0]), keys, problem.target_dF)
    e = jnp.abs(est.dtheta - problem.truth) / problem.truth
    own = jnp.abs(problem.own_dtheta - problem.truth) / problem.truth
    p = est.novel.astype(e.dtype)
    over = jax.nn.relu(jnp.max(s_dF, axis=1) / top - 1.0)
    parts = ObjectiveParts(
        error=e,
        p_novel=p,
        final_error=jnp.where(est.novel, own, e),
        overpress=over,
        samples_dF=s_dF,
    )
    return _combine(parts, own, penalty, range_penalty), parts


# -------------------------------------------------------------- the loop
def anneal_relax(relax: Relax, frac, anneal):
    """Temperatures at training progress ``frac`` in [0, 1]: geometric from 1x to ``anneal``x."""
    f = jnp.asarray(anneal, jnp.float32) ** jnp.asarray(frac, jnp.float32)
    return Relax(*(t * f for t in relax))


def tune(
    params0: TuneParams,
    problem: TuneProblem,
    key,
    *,
    steps: int = 300,
    learning_rate: float = 0.02,
    relax: Relax = Relax(),
    anneal: float = 0.25,
    n: int = 3,
    order: int = 2,
    penalty=0.05,
    range_penalty=1.0,
    sensor: SensorModel = IDEAL,
    optimizer=None,
    tune_umbral: bool = True,
    resample_noise: bool = True,
) -> TuneResult:
    """Learn the parameters with optax on :func:`relaxed_objective` (a ``lax.scan``).

    Args:
      params0: the starting point (e.g. :func:`params_from_policy` of the
        hand-fitted policy).
      problem: training objects.
      key: ``jax.random`` key; step s draws the sensor noise from
        ``fold_in(key, s)`` when ``resample_noise`` (else one fixed draw).
      steps: optimisation steps (static, > 0).
      learning_rate: adam's step size (> 0), unless ``optimizer`` is given.
      relax: initial temperatures; annealed to ``anneal`` times them.
      anneal: final / initial temperature ratio, in (0, 1].
      n, order: samples and Eq. 5 order (static).
      penalty: cost per novel object (relative error units).
      range_penalty: weight of the over-range hinge.
      sensor: sensor model of the measurements.
      optimizer: an ``optax.GradientTransformation`` (default: adam with
        global-norm clipping at 1).
      tune_umbral: learn U too (else it stays at ``params0``'s).
      resample_noise: fresh sensor noise every step (a stochastic objective).

    Returns:
      :class:`TuneResult`.  Jit the call with ``steps``, ``n``, ``order``,
      ``optimizer``, ``tune_umbral``, ``resample_noise`` static.

    Raises:
      StiffjaxInputError: (eager) steps <= 0, learning rate <= 0, a
        temperature <= 0, anneal outside (0, 1], bad n / order / penalty.
    """
    if not isinstance(steps, (int, np.integer)) or steps <= 0:
        V.fail(f"steps must be a positive integer, got {steps!r}.")
    if V.is_concrete(learning_rate):
        V.check_scalar_range("learning_rate", learning_rate, lo=0.0, lo_open=True)
    if V.is_concrete(anneal):
        V.check_scalar_range("anneal", anneal, lo=0.0, hi=1.0, lo_open=True)
    check_relax(relax)
    _check_common(n, order, penalty)
    if V.is_concrete(range_penalty):
        V.check_scalar_range("range_penalty", range_penalty, lo=0.0)
    if not isinstance(params0, TuneParams):
        V.fail(
            f"params0 must be a TuneParams (see params_from_policy), got {type(params0).__name__}."
        )
    opt = optimizer or optax.chain(optax.clip_by_global_norm(1.0), optax.adam(learning_rate))
    mask = TuneParams(*([1.0] * 5 + [1.0 if tune_umbral else 0.0]))

    def loss_fn(p, k, rel):
        return relaxed_objective(
            p,
            problem,
            k,
            rel,
            n=n,
            order=order,
            penalty=penalty,
            range_penalty=range_penalty,
            sensor=sensor,
        )[0]

    grad_fn = jax.value_and_grad(loss_fn)

    def body(carry, s):
        p, state = carry
        k = jax.random.fold_in(key, s) if resample_noise else key
        rel = anneal_relax(relax, s / max(steps - 1, 1), anneal)
        loss, g = grad_fn(p, k, rel)
        g = jax.tree_util.tree_map(lambda gi, m: gi * m, g, mask)
        upd, state = opt.update(g, state, p)
        return (optax.apply_updates(p, upd), state), (loss, optax.tree.norm(g))

    (p, _), (loss, gn) = jax.lax.scan(body, (params0, opt.init(params0)), jnp.arange(steps))
    return TuneResult(params=p, loss=loss, grad_norm=gn)


__all__ = [
    "Relax",
    "TuneParams",
    "TuneProblem",
    "TuneResult",
    "RelaxedEstimate",
    "ObjectiveParts",
    "check_relax",
    "params_from_policy",
    "policy_from_params",
    "umbral_of",
    "soft_clip",
    "relaxed_next_step",
    "relaxed_read_force",
    "relaxed_sample_position",
    "smooth_signed_error",
    "relaxed_estimate",
    "make_problem",
    "relaxed_objective",
    "hard_objective",
    "anneal_relax",
    "tune",
]
