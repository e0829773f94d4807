"""The settings of a closed-loop grasp, as one pytree: :class:`GraspOptions`.

:func:`stiffjax.grasp` (the analytic joint, :mod:`stiffjax.pipeline`) takes
its sampling, estimator, motor and recording settings as one
:class:`GraspOptions` instead of a keyword each; the MJX finger's loop
(:func:`sims.grasp_mjx`) shares the fields that mean the same thing there.

The options are a pytree (like ``mjx.Option``): the fields that set array
shapes or choose a code path (``n_samples``, ``order``, ``generator``,
``learn_novel``, ``learn_points``, ``t_end``, ``dt``, ``record_every``,
``extrapolate``) are static metadata, part of a jitted program's cache key;
the others (``span``, ``umbral``, ``go_A``, ``load``, ``load_onset``,
``sensor``, ``settle_tol``) are leaves, traced under ``jit`` and mapped by
``vmap``, so a sweep over U or over a load shares one compiled program::

    grasp = jax.jit(stiffjax.pipeline.grasp_unchecked)
    opts = GraspOptions(umbral=10.0, go_A=0.08)
    out = grasp(tmap, vam, objs, 8.0, 0.2, opts)
    out = grasp(tmap, vam, objs, 8.0, 0.2, opts.replace(load=100.0))  # no recompile
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax

from .sensor import IDEAL, SensorModel

_STATIC = (
    "n_samples",
    "order",
    "generator",
    "learn_novel",
    "learn_points",
    "t_end",
    "dt",
    "record_every",
    "extrapolate",
)
_TRACED = ("span", "umbral", "go_A", "load", "load_onset", "sensor", "settle_tol")


@dataclasses.dataclass(frozen=True)
class GraspOptions:
    """Settings of a closed-loop grasp (:func:`stiffjax.grasp`).

    Attributes:
      n_samples: initial samples per object (force levels, or the position
        policy's presses); static.
      span: force-control sampling: the levels cover the lower ``span`` of
        the map's force range (unused with a position policy).
      umbral: U [%] of the estimator's novelty test (Eq. 4).
      order, generator: Eq. 5's number of coefficients and the displacement
        generator (:func:`stiffjax.estimate`); static.
      learn_novel: the paper's rule (default): the objects come in order and
        one the map finds novel (DP > U) is pressed through the force range
        (``learn_points`` readings), added as a new column and grasped from
        it; ``False``: every object is grasped from the map as given. Static.
      learn_points: readings of that press; static.
      go_A: GO coefficient A [s] (the move is done at about 5.3 A).
      t_end, dt: the analytic joint's duration and time step [s]; static.
      load, load_onset: external load torque τ_ext [N·mm] opposing flexion,
        applied from ``load_onset`` [s] on.
      sensor: the force sensor of the samples and of the press through the range.
      settle_tol: relative band of the settling time.
      record_every: keep every k-th step of the trajectories; static.
      extrapolate: allow F_T above the learned force range (checked by
        :func:`stiffjax.grasp` only); static.
    """

    n_samples: int = 3
    span: Any = 0.5
    umbral: Any = 10.0
    order: int = 2
    generator: str = "monotone"
    learn_novel: bool = True
    learn_points: int = 32
    go_A: Any = 0.1
    t_end: float = 1.0
    dt: float = 5e-4
    load: Any = 0.0
    load_onset: Any = 0.0
    sensor: SensorModel = IDEAL
    settle_tol: Any = 0.02
    record_every: int = 10
    extrapolate: bool = False

    def replace(self, **changes) -> GraspOptions:
        """A copy with ``changes`` (field names; an unknown name is a TypeError)."""
        return dataclasses.replace(self, **changes)


jax.tree_util.register_dataclass(GraspOptions, data_fields=list(_TRACED), meta_fields=list(_STATIC))


def grasp_options(options: GraspOptions | None = None, **changes) -> GraspOptions:
    """``options`` (default :class:`GraspOptions`) with the fields ``changes`` replaced.

    Raises:
      TypeError: ``options`` is not a :class:`GraspOptions`, or a change
        names no field of it.
    """
    if options is None:
        options = GraspOptions()
    if not isinstance(options, GraspOptions):
        raise TypeError(f"options must be a stiffjax GraspOptions, got {type(options).__name__}.")
    return options.replace(**changes) if changes else options


__all__ = ["GraspOptions", "grasp_options"]
