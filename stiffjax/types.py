"""Pytree types of the displacement neural estimator.

Every type is a ``NamedTuple`` of arrays, so it flows through ``jax.jit``,
``jax.vmap`` and ``jax.lax.scan`` unchanged, and every function that takes one
is pure: state goes in, new state comes out.

Notation (paper, Section 3.1):

* ΔF   force increment from the initial contact force F_0 (``dF``).
* Δθ   joint displacement increment from first contact (``dtheta``); linear
       (gripper) or angular (finger): the estimator is unit-agnostic.
* Z_ij cell weight of the topographic map: the Δθ that produced the force
       increment of row i on learned object (column) j.
* U    the "umbral" (threshold) on the decision parameter DP, in percent.
"""

from __future__ import annotations

from typing import NamedTuple

import jax

Array = jax.Array


class TopoMap(NamedTuple):
    """The topographic map: rows are force increments, columns learned objects.

    Attributes:
      z: ``[rows, capacity]`` cell weights Z_ij = Δθ (row i, column j).  Row
        index first, as in the paper, so that reading every column at one ΔF
        is a contiguous row read; inactive columns hold zeros.
      row_dF: ``[rows]`` the uniform, increasing ΔF grid of the rows, from 0
        (first contact) to ``row_dF[-1]`` (the learned force range).
      active: ``[capacity]`` bool mask of the columns in use.
      size: int32 scalar, number of active columns (they are ``0..size-1``).
      col_mean: ``[capacity]`` mean Δθ of each column over the rows: a
        stiffness order (larger = softer), used by the "bracket" umbral norm.
      gap: float scalar, the unit of U (Fig. 5): the mean, over consecutive
        *training* curves ordered by stiffness, of the area between them over
        the ΔF span, measured in the metric of Eq. 3 (``|err(Z_a, Z_b)|`` =
        ``sqrt|Z_a² - Z_b²|``), the metric DP lives in.  Fixed at learning.
      gap_dtheta: the same area measured as plain ``|Z_a - Z_b|`` (a mean
        displacement gap); the ``"training_dtheta"`` norm uses it.
      dropped: int32 scalar, novel curves refused because the map was full.
    """

    z: Array
    row_dF: Array
    active: Array
    size: Array
    col_mean: Array
    gap: Array
    gap_dtheta: Array
    dropped: Array

    @property
    def rows(self) -> int:
        return self.z.shape[-2]

    @property
    def capacity(self) -> int:
        return self.z.shape[-1]


class Estimate(NamedTuple):
    """Output of :func:`stiffjax.estimate` for one object (add axes under vmap).

    Attributes:
      dtheta: Δθ_T, the displacement expected to produce the target ΔF_T
        (Eq. 6).  For a novel object this is still the interpolated estimate
        from the nearest column; the stream replaces it once the object's
        curve is learned.
      dp: DP = max_n |err_n| (Eq. 4).
      column: j*, the nearest learned column.
      novel: ``dp > U_abs`` (Eq. 4 decision): the object should be pressed
        through the whole range and added with :func:`stiffjax.add_curve`.
      err: ``[n]`` the signed errors err_n of the samples (Eq. 3).
      err_target: err_T, the Eq. 5 polynomial at ΔF_T.
      z_target: Z_{i T j*}, the chosen column read at ΔF_T.
      umbral_abs: U_abs, the threshold in displacement units.
      status: int32 bitfield of :class:`stiffjax.Status` bits (0 = ok).
    """

    dtheta: Array
    dp: Array
    column: Array
    novel: Array
    err: Array
    err_target: Array
    z_target: Array
    umbral_abs: Array
    status: Array


class Stream(NamedTuple):
    """A stream of unknown objects met one after another.

    Attributes:
      samples_dF, samples_dtheta: ``[objects, n_samples]`` initial samples.
      curves_dF, curves_dtheta: ``[objects, points]`` each object's full
        curve, pressed and learned only if the object turns out novel.
      target_dF: ``[objects]`` target force increment ΔF_T = F_T - F_0.
    """

    samples_dF: Array
    samples_dtheta: Array
    curves_dF: Array
    curves_dtheta: Array
    target_dF: Array


class StreamOut(NamedTuple):
    """Per-object results of :func:`stiffjax.run_stream`.

    Attributes:
      dtheta: ``[objects]`` final Δθ_T: interpolated (Eq. 6) for known
        objects, read from the newly added column for novel ones.
      dp: ``[objects]`` decision parameter DP (Eq. 4).
      column: ``[objects]`` column used for the final estimate.
      novel: ``[objects]`` DP > U_abs.
      added: ``[objects]`` the novel object was added (False if map full).
      map_size: ``[objects]`` map size after each object.
      status: ``[objects]`` status bits.
      tmap: the map after the whole stream.
    """

    dtheta: Array
    dp: Array
    column: Array
    novel: Array
    added: Array
    map_size: Array
    status: Array
    tmap: TopoMap


class PositionPolicy(NamedTuple):
    """Position-control sampling rule of Eqs. 1-2.

    The next displacement step is ``Σ_i a_i r^i`` of the normalised measured
    slope ``r = R / r_max`` (R = ΔF_i / Δθ_i, Eq. 2) when ``R <= r_max / 2``,
    else the constant step ``r0`` (very stiff objects).

    Attributes:
      coeffs: ``[degree + 1]`` polynomial coefficients a_i, lowest power
        first, in the normalised slope ``R / r_max`` (conditioning).
      r_max: R_max, the largest slope seen on the learned curves.
      r0: R_0 of Eq. 1, the step taken for slopes above ``r_max / 2``.
      first_step: Δθ_1, the first (blind) increment from contact.
      min_step, max_step: the step is clipped to the range of ideal steps
        seen in training (a polynomial extrapolates badly past its data).
    """

    coeffs: Array
    r_max: Array
    r0: Array
    first_step: Array
    min_step: Array
    max_step: Array
