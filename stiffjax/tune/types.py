"""The pytrees of the tuner: temperatures, parameters, the problem, results."""

from __future__ import annotations

from typing import NamedTuple

import jax

from .. import laws
from ..types import TopoMap

Array = jax.Array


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
