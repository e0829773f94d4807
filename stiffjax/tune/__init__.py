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

Modules: :mod:`~stiffjax.tune.types` (the pytrees), :mod:`~stiffjax.tune.params`
(parameters <-> the Eq. 1 policy), :mod:`~stiffjax.tune.relax` (the relaxations,
each the library's own step with a smooth piece passed in),
:mod:`~stiffjax.tune.problem` (the training objects), :mod:`~stiffjax.tune.objective`
(relaxed and hard objectives), :mod:`~stiffjax.tune.loop` (the optax loop).
"""

from .loop import anneal_relax, tune
from .objective import hard_objective, relaxed_objective
from .params import check_common, check_relax, params_from_policy, policy_from_params, umbral_of
from .problem import make_problem, press_interp, true_force
from .relax import (
    relaxed_estimate,
    relaxed_next_step,
    relaxed_read_force,
    relaxed_sample_position,
    smooth_signed_error,
    soft_clip,
    straight_through_round,
)
from .types import ObjectiveParts, Relax, RelaxedEstimate, TuneParams, TuneProblem, TuneResult

__all__ = [
    "ObjectiveParts",
    "Relax",
    "RelaxedEstimate",
    "TuneParams",
    "TuneProblem",
    "TuneResult",
    "anneal_relax",
    "check_common",
    "check_relax",
    "hard_objective",
    "make_problem",
    "params_from_policy",
    "policy_from_params",
    "press_interp",
    "relaxed_estimate",
    "relaxed_next_step",
    "relaxed_objective",
    "relaxed_read_force",
    "relaxed_sample_position",
    "smooth_signed_error",
    "soft_clip",
    "straight_through_round",
    "true_force",
    "tune",
    "umbral_of",
]
