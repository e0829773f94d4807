"""Closed-loop grasp results and their metrics, shared by the analytic and the MJX loops.

:func:`stiffjax.grasp` (analytic joint, :mod:`stiffjax.pipeline`) and
:func:`sims.grasp_mjx` (MJX finger) return the same :class:`GraspOut`; the
metrics here (settling time, overshoot, the summary of a batch) are computed
the same way for both.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np


class GraspOut(NamedTuple):
    """Per-object results of a closed-loop grasp (leading axis: objects; ``T'`` recorded steps).

    Attributes:
      force: reached force above first contact ΔF [N] at the end of the run.
      rel_error: ``|force - F_T| / F_T`` (inf for a flagged, unusable object).
      target_F: F_T [N]; K: co-contraction used (after clipping).
      dtheta_T: the estimator's Δθ_T (the platform's displacement unit).
      theta_cmd: virtual target angle θ_c [rad] sent to the VAM.
      A_start, A_target: ``[2]`` GO start and target tensions (A1, A2).
      overshoot_theta, overshoot_F: ``max(0, (max x - x_end) / x_end)``.
      settle_time, settle_time_theta: time [s] after which F (θ) stays within
        the settling band of its end value (the run's end if it never does).
      t: ``[T']`` recorded times [s]; A1, A2, theta, F: ``[n, T']`` trajectories.
      status: int32 bits (:class:`stiffjax.Status`): the estimator's, the
        motor command's (UNREACHABLE, K_RANGE), NOT_SETTLED, NONFINITE.
      novel: DP > U for the map as it stood when the object came (Eq. 4).
      learned: the object was pressed through the range and added to the map
        (the paper's rule for a novel object), then grasped from its own column.
      map_size: columns of the map after the object.
      presses: presses of the object: the sampling press, plus the press
        through the range when learned.
      tmap: the map after the whole batch (grown by the learned objects).
      force_at_estimate: analytic loop only (else ``None``): the object's
        true force at Δθ_T, the force a perfect position servo would reach.
      theta0, theta_end, tension: MJX loop only (else ``None``): measured
        first contact and end angle, commanded tendon tensions ``[n, T', 2]``.
    """

    force: Any
    rel_error: Any
    target_F: Any
    K: Any
    dtheta_T: Any
    theta_cmd: Any
    A_start: Any
    A_target: Any
    overshoot_theta: Any
    overshoot_F: Any
    settle_time: Any
    settle_time_theta: Any
    t: Any
    A1: Any
    A2: Any
    theta: Any
    F: Any
    status: Any
    novel: Any
    learned: Any
    map_size: Any
    presses: Any
    tmap: Any
    force_at_estimate: Any = None
    theta0: Any = None
    theta_end: Any = None
    tension: Any = None


def settle_time(x, t, tol):
    """Time after which ``x`` stays within ``tol |x_end|`` of its end value, along the last axis.

    Args:
      x: ``[..., T]`` trajectory; t: ``[T]`` times.
      tol: relative band.

    Returns:
      ``(time, settled)``: ``settled`` is False when ``x`` was still outside
      the band within the last 5 % of the run.
    """
    x = jnp.asarray(x)
    T = x.shape[-1]
    end = x[..., -1:]
    out = jnp.abs(x - end) > tol * jnp.maximum(jnp.abs(end), 1e-9)
    idx = jnp.max(jnp.where(out, jnp.arange(T), -1), axis=-1)
    settled = idx < T - 1 - T // 20
    return jnp.where(idx < 0, 0.0, jnp.asarray(t)[jnp.minimum(idx + 1, T - 1)]), settled


def overshoot(x):
    """``max(0, (max x - x_end) / |x_end|)`` along the last axis."""
    x = jnp.asarray(x)
    end = x[..., -1]
    return jnp.maximum(0.0, (jnp.max(x, axis=-1) - end) / jnp.maximum(jnp.abs(end), 1e-9))


def summarize(out: GraspOut) -> dict:
    """The batch in numbers (NumPy floats): errors, overshoot, settling, flags, learning.

    Error, overshoot and settling statistics are over the usable objects
    (finite ``rel_error``); ``flagged`` counts every object with a status bit.
    """
    e = np.asarray(out.rel_error, np.float64)
    use = np.isfinite(e)
    learned = np.asarray(out.learned)
    res = {
        "n": int(use.sum()),
        "flagged": int(np.sum(np.asarray(out.status) != 0)),
        "novel_fraction": float(np.mean(np.asarray(out.novel))),
        "learned_fraction": float(np.mean(learned)),
        "presses_per_object": float(np.mean(np.asarray(out.presses))),
        "map_size": int(np.asarray(out.map_size)[-1]),
    }
    if not use.any():
        return res
    st = np.asarray(out.settle_time)[use]
    res.update(
        median_err_pct=float(100 * np.median(e[use])),
        p95_err_pct=float(100 * np.percentile(e[use], 95)),
        max_overshoot_theta_pct=float(100 * np.max(np.asarray(out.overshoot_theta)[use])),
        max_overshoot_F_pct=float(100 * np.max(np.asarray(out.overshoot_F)[use])),
        median_settle_s=float(np.median(st)),
        p95_settle_s=float(np.percentile(st, 95)),
    )
    if out.force_at_estimate is not None:
        f_est = np.asarray(out.force_at_estimate, np.float64)[use]
        f_t = np.asarray(out.target_F, np.float64)[use]
        res["median_estimate_err_pct"] = float(100 * np.median(np.abs(f_est - f_t) / f_t))
    return res


def learned_fields(stream_out, n_sample_presses: int = 1):
    """``(novel, learned, map_size, presses)`` of a grasp from a :func:`stiffjax.run_stream`."""
    added = jnp.asarray(stream_out.added)
    return (
        stream_out.novel,
        added,
        stream_out.map_size,
        n_sample_presses + added.astype(jnp.int32),
    )


__all__ = ["GraspOut", "learned_fields", "overshoot", "settle_time", "summarize"]
