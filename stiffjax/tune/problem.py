"""The training objects of the tuning objective (:func:`make_problem`)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .. import laws, validate
from ..sensor import IDEAL, SensorModel
from ..topomap import read_cell, resample_curve, validate_map
from ..types import TopoMap
from .types import TuneProblem


def press_interp(press_dF, press_dtheta, dtheta):
    """Force of a pressed curve at ``dtheta`` (from (0, 0); last segment extended)."""
    xp = jnp.concatenate([jnp.zeros(1, press_dtheta.dtype), press_dtheta])
    fp = jnp.concatenate([jnp.zeros(1, press_dF.dtype), jax.lax.cummax(press_dF)])
    f = jnp.interp(dtheta, xp, fp)
    dx = xp[-1] - xp[-2]
    s = (fp[-1] - fp[-2]) / jnp.where(dx > 0, dx, 1.0)
    return jnp.where(dtheta > xp[-1], fp[-1] + s * (dtheta - xp[-1]), f)


def true_force(problem: TuneProblem, i_obj, dtheta):
    if problem.press_dF is None:
        obj = jax.tree_util.tree_map(lambda x: x[i_obj], problem.objs)
        return laws.force(obj, dtheta)
    return press_interp(problem.press_dF[i_obj], problem.press_dtheta[i_obj], dtheta)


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
        validate.fail(
            f"target_dF must have shape [objects] = ({n_obj},), got {np.shape(target_dF)}."
        )
    if validate.is_concrete(target_dF) and (
        not np.all(np.isfinite(target_dF)) or np.any(np.asarray(target_dF) <= 0)
    ):
        validate.fail("target_dF must be positive and finite for every training object.")
    key = jax.random.PRNGKey(0) if key is None else key
    if presses is not None:
        presses = tuple(jnp.asarray(p, tmap.z.dtype) for p in presses)
        if (
            len(presses) != 2
            or np.shape(presses[0]) != np.shape(presses[1])
            or np.ndim(presses[0]) != 2
            or np.shape(presses[0])[0] != n_obj
        ):
            validate.fail(
                f"presses must be two [objects, points] arrays for {n_obj} objects, got shapes "
                f"{[np.shape(p) for p in presses]}."
            )
    if truth is not None:
        truth = jnp.asarray(truth, tmap.z.dtype)
        if np.shape(truth) != (n_obj,):
            validate.fail(f"truth must have shape ({n_obj},), got {np.shape(truth)}.")
    # One compiled program (eager op-by-op dispatch would compile dozens).
    return problem_core(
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
def problem_core(tmap, objs, target_dF, r_max, sensor, points, key, presses, truth):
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
