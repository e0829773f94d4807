"""The closed loop on the analytic platform: sample -> estimate -> VAM -> GO -> joint.

One call, :func:`grasp`, takes the inputs of the paper's architecture, the
target force F_T and the co-contraction K, and a batch of unknown objects
(:class:`stiffjax.laws.Objects`), and for every object (``vmap``):

1. samples it (force control at n levels, or the Eq. 1 position policy)
   through the sensor model;
2. estimates Δθ_T with the topographic map (Eqs. 3-6); an object the map
   finds novel (DP > U) is pressed through the force range, added as a new
   column and grasped from its own column (the paper's rule; the objects
   come one after another, as a :func:`stiffjax.run_stream`);
3. turns ``(K, θ_c)`` into target tensions with the VAM, where
   ``θ_c = Δθ_T / L + L F_T / κ(K)`` is the angle the compliant joint must
   aim at to hold F_T at Δθ_T (:func:`stiffjax.joint.virtual_target`);
4. shapes the move from the rest tensions to the target with GO;
5. integrates the opponent-muscle joint against the object's law, with an
   optional external load torque;

and returns the reached force, the trajectories of A1, A2, θ and F, the
error ``|F - F_T| / F_T``, overshoot and settling time.

:func:`plan_tensions` (steps 3-4) is plant-independent: it gives the
``[T, 2]`` per-step commands that :func:`stiffjax.joint.simulate` here, or
the MJX finger of ``sims``, executes.

Units: Δθ_T and object deformation in mm (the estimator's curves),
joint angle in rad (``θ = δ / L``), force in N, torque in N·mm, time in s.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from . import grasp_metrics, joint, laws, validate
from .estimator import check_options, estimate_unchecked
from .go import go_trajectory
from .grasp_metrics import GraspOut, learned_fields, overshoot, settle_time
from .grasp_options import GraspOptions, grasp_options
from .sampling import force_levels
from .status import Status
from .stream import run_stream
from .topomap import learn_map, validate_map
from .types import PositionPolicy, Stream, TopoMap
from .vam import VAM, erg_sample, vam_apply, vam_fit


# ----------------------------------------------------------------- setup
def learn_vam(
    key,
    params: joint.JointParams = joint.JointParams(),
    n: int = 256,
    *,
    K_range=(0.05, 0.95),
    noise_std: float = 0.0,
    load=0.0,
) -> VAM:
    """VAM learning phase on the free joint: ERG tensions, settled angles, least squares.

    Args:
      key: ``jax.random`` key.
      params: the joint the ERG drives (no object in contact).
      n: number of ERG movements.
      K_range: co-contraction range explored.
      noise_std: angle reading noise [rad].
      load: external load torque during learning [N·mm].

    Returns:
      The fitted :class:`stiffjax.vam.VAM` mapping ``(K, θ [rad]) -> (A1, A2)``.
    """
    s, r = erg_sample(
        key, n, lambda A: joint.equilibrium(params, A, load), K_range=K_range, noise_std=noise_std
    )
    return vam_fit(s, r)


def analytic_map(
    n_train: int = 8, dF_max: float = 10.0, rows: int = 64, capacity: int = 64, points: int = 32
) -> TopoMap:
    """A topographic map learned on :func:`stiffjax.laws.training_objects` (noise-free presses)."""
    cdF, cdt = laws.learning_curves(laws.training_objects(n_train), dF_max, points)
    return learn_map(cdF, cdt, rows=rows, capacity=capacity, dF_max=dF_max)


# ------------------------------------------------------------- commands
def plan_tensions(vam: VAM, params: joint.JointParams, K, theta_T, F_T, t, go_A):
    """Target tensions from the VAM and their GO-shaped trajectory.

    Args:
      vam: maps ``(K, θ [rad]) -> (A1, A2)``.
      params: joint parameters (for the force channel's κ(K) and L).
      K: co-contraction (valid, see :func:`stiffjax.joint.clip_K`).
      theta_T: target angle [rad].
      F_T: target force [N].
      t: ``[T]`` times of the steps [s].
      go_A: GO coefficient [s].

    Returns:
      ``(tensions [T, 2], A_start [2], A_target [2], theta_cmd, status)``:
      ``A_start`` is the VAM's command for θ = 0 (rest on the object);
      tensions outside [0, 1] are clipped with ``Status.UNREACHABLE``.
    """
    theta_cmd = joint.virtual_target(params, K, theta_T, F_T)
    a_start, st0 = joint.clip_tensions(vam_apply(vam, jnp.stack([K, jnp.zeros_like(K)])))
    a_tgt, st1 = joint.clip_tensions(vam_apply(vam, jnp.stack([K, theta_cmd])))
    return go_trajectory(t, a_start, a_tgt, go_A), a_start, a_tgt, theta_cmd, st0 | st1


# ---------------------------------------------------------------- grasp
def grasp_unchecked(
    tmap: TopoMap,
    vam: VAM,
    objs: laws.Objects,
    target_F,
    K,
    options: GraspOptions | None = None,
    *,
    params: joint.JointParams = joint.JointParams(),
    key=None,
    policy: PositionPolicy | None = None,
    **changes,
) -> GraspOut:
    """:func:`grasp` without eager checks.

    ``jax.jit`` it as it is (``options`` is a pytree whose shape-setting
    fields are static), or with ``functools.partial`` binding option fields
    as keywords (``changes``), which then are constants of the program.
    """
    o = grasp_options(options, **changes)
    key = jax.random.PRNGKey(0) if key is None else key
    k_samples, k_press = jax.random.split(key)
    n_obj = objs.family.shape[0]
    target_F = jnp.broadcast_to(jnp.asarray(target_F, jnp.float32), (n_obj,))
    Kc, st_k = joint.clip_K(jnp.broadcast_to(jnp.asarray(K, jnp.float32), (n_obj,)))

    # 1. samples (F_0 = 0: the joint starts in contact with no force).
    if policy is None:
        levels = force_levels(tmap.row_dF[-1], o.n_samples, o.span)
        s_dF, s_dt = laws.force_samples(objs, levels, sensor=o.sensor, key=k_samples)
    else:
        s_dF, s_dt = laws.position_samples(
            objs, policy, o.n_samples, sensor=o.sensor, key=k_samples
        )
    # 2. estimate, objects in order; a novel one is pressed through the range, added to
    # the map and grasped from its own column (the paper's rule)
    if o.learn_novel:
        cdF, cdt = laws.learning_curves(
            objs, tmap.row_dF[-1], o.learn_points, sensor=o.sensor, key=k_press
        )
        est = run_stream(
            tmap,
            Stream(s_dF, s_dt, cdF, cdt, target_F),
            o.umbral,
            order=o.order,
            generator=o.generator,
        )
        novel, learned, map_size, presses = learned_fields(est)
        tmap_out = est.tmap
    else:
        one_est = functools.partial(estimate_unchecked, order=o.order, generator=o.generator)
        est = jax.vmap(one_est, in_axes=(None, 0, 0, 0, None))(tmap, s_dF, s_dt, target_F, o.umbral)
        novel, learned = est.novel, jnp.zeros(n_obj, bool)
        map_size, presses = jnp.full(n_obj, tmap.size), jnp.ones(n_obj, jnp.int32)
        tmap_out = tmap
    ok_est = jnp.isfinite(est.dtheta) & jnp.isfinite(target_F) & (target_F > 0)
    dtheta_T = jnp.where(ok_est, est.dtheta, 0.0)
    f_safe = jnp.where(ok_est, target_F, 0.0)

    dt = o.dt
    T = int(round(o.t_end / dt))
    t = dt * jnp.arange(1, T + 1, dtype=jnp.float32)
    load_traj = jnp.where(t >= o.load_onset, jnp.asarray(o.load, jnp.float32), 0.0)

    def one(obj, K1, dth, fT):
        # 3-4. VAM + GO.
        tens, a_st, a_tgt, th_cmd, st = plan_tensions(
            vam, params, K1, dth / params.lever, fT, t, o.go_A
        )
        # 5. joint against the object.
        traj = joint.simulate(params, tens, dt, obj=obj, load=load_traj)
        st_F, ok_F = settle_time(traj.force, t, o.settle_tol)
        st_th, ok_th = settle_time(traj.theta, t, o.settle_tol)
        st = st | jnp.where(ok_F & ok_th, 0, int(Status.NOT_SETTLED))
        return (
            traj.force[-1],
            th_cmd,
            a_st,
            a_tgt,
            overshoot(traj.theta),
            overshoot(traj.force),
            st_F,
            st_th,
            tens,
            traj,
            st,
        )

    (f_end, th_cmd, a_st, a_tgt, os_th, os_f, st_f, st_th, tens, traj, st_m) = jax.vmap(one)(
        objs, Kc, dtheta_T, f_safe
    )
    rel = jnp.abs(f_end - target_F) / jnp.where(ok_est, target_F, 1.0)
    finite = ok_est & jnp.isfinite(f_end)
    status = est.status | st_k | st_m | jnp.where(finite, 0, int(Status.NONFINITE))
    sl = slice(o.record_every - 1, None, o.record_every)
    return GraspOut(
        force=f_end,
        rel_error=jnp.where(finite, rel, jnp.inf),
        target_F=target_F,
        K=Kc,
        dtheta_T=est.dtheta,
        theta_cmd=th_cmd,
        A_start=a_st,
        A_target=a_tgt,
        overshoot_theta=os_th,
        overshoot_F=os_f,
        settle_time=st_f,
        settle_time_theta=st_th,
        t=t[sl],
        A1=tens[:, sl, 0],
        A2=tens[:, sl, 1],
        theta=traj.theta[:, sl],
        F=traj.force[:, sl],
        status=status.astype(jnp.int32),
        novel=novel,
        learned=learned,
        map_size=map_size,
        presses=presses,
        tmap=tmap_out,
        force_at_estimate=laws.force(objs, dtheta_T),
    )


def grasp(
    tmap: TopoMap,
    vam: VAM,
    objs: laws.Objects,
    target_F,
    K,
    options: GraspOptions | None = None,
    *,
    params: joint.JointParams = joint.JointParams(),
    key=None,
    policy: PositionPolicy | None = None,
    **changes,
) -> GraspOut:
    """Grasp a batch of unknown objects with force F_T at co-contraction K (analytic platform).

    Pure and un-jitted; for speed jit :func:`grasp_unchecked`, which this
    calls after checking its inputs.

    Args:
      tmap: the learned topographic map (force rows up to ``row_dF[-1]``).
      vam: motor map ``(K, θ [rad]) -> (A1, A2)`` (:func:`learn_vam`).
      objs: ``[N]`` objects of unknown stiffness (:mod:`stiffjax.laws`).
      target_F: F_T [N], scalar or ``[N]``.
      K: co-contraction in (0, 1), scalar or ``[N]`` (the paper: 0.2).
      options: the settings (:class:`stiffjax.grasp_options.GraspOptions`:
        sampling, estimator, the paper's rule for a novel object, GO, time,
        external load, sensor, settling band, recording); default
        ``GraspOptions()``.
      params: joint parameters.
      key: ``jax.random`` key for the sensor noise of the samples.
      policy: a :class:`stiffjax.PositionPolicy` for position-control
        sampling (``None``: force control at ``options.n_samples`` levels
        over the lower ``options.span`` of the force range).
      **changes: option fields to replace in ``options``
        (``grasp(..., umbral=0.0)`` is ``grasp(..., GraspOptions(umbral=0.0))``).

    Returns:
      A :class:`GraspOut` (``learned``, ``presses`` and ``tmap`` say what
      was learned; ``stiffjax.grasp_metrics.summarize`` gives the numbers).

    Raises:
      StiffjaxInputError: K outside (0, 1); F_T not positive, above the
        learned range, or above what the muscles can hold at this K (even
        at zero displacement); a VAM that is not 2 -> 2; bad time settings.
    """
    o = grasp_options(options, **changes)
    validate_map(tmap)
    if not isinstance(vam, VAM) or vam.inputs != 2 or vam.outputs != 2:
        validate.fail(
            "vam must be a stiffjax VAM mapping (K, theta) -> (A1, A2) (W of shape [2, 3])."
        )
    joint.check_K(K)
    if not (o.dt > 0 and o.t_end > o.dt):
        validate.fail(f"need dt > 0 and t_end > dt, got dt={o.dt}, t_end={o.t_end}.")
    if o.record_every < 1:
        validate.fail(f"record_every must be >= 1, got {o.record_every}.")
    check_options(o.n_samples, o.order, "training", o.generator)
    if not isinstance(o.learn_points, (int, np.integer)) or o.learn_points < 2:
        validate.fail(
            f"learn_points (readings of a press through the range) must be >= 2, got "
            f"{o.learn_points!r}."
        )
    if validate.is_concrete(o.go_A):
        validate.check_scalar_range("go_A (GO coefficient, s)", o.go_A, lo=0.0, lo_open=True)
    if validate.is_concrete(target_F, K):
        f = np.asarray(target_F, np.float64)
        if not np.all(np.isfinite(f)) or np.any(f <= 0):
            validate.fail(
                "target_F must be positive and finite (F_T above the contact force F_0 = 0), got "
                f"{target_F!r}."
            )
        top = float(tmap.row_dF[-1])
        if not o.extrapolate and np.any(f > top):
            validate.fail(
                f"target_F {float(np.max(f)):.4g} N is above the learned force range {top:.4g} N: "
                "learn the map to that force or pass extrapolate=True (GraspOptions)."
            )
        fmax = np.asarray(joint.max_force(params, jnp.asarray(K, jnp.float32)))
        if np.any(np.broadcast_to(f, np.broadcast_shapes(f.shape, fmax.shape)) >= fmax):
            validate.fail(
                f"target_F {target_F!r} N cannot be reached at K = {K!r}: the muscles saturate at "
                f"{float(np.min(fmax)):.4g} N even at zero displacement (tensions in [0, 1], "
                "stiffness k(2K)). Raise K towards 0.5 or lower F_T."
            )
    if validate.is_concrete(objs):
        laws.objects_from_params(objs.family, objs.p1, objs.p2)  # validates
    return grasp_unchecked(tmap, vam, objs, target_F, K, o, params=params, key=key, policy=policy)


summarize = grasp_metrics.summarize
