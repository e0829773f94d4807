"""A low-latency entry point for a robot's control loop (one object at a time).

``jax.jit(estimate)`` pays per call for flattening the map pytree, a dozen
argument transfers and nine result arrays.  :class:`RealtimeEstimator`
compiles once, ahead of time, a function of a single packed input vector
with the map baked in as a constant, and returns a single packed vector: one
transfer each way, so a call costs little more than the dispatch itself.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import validate as V
from .estimator import check_inputs, check_options, estimate_unchecked
from .topomap import compact_map, validate_map
from .types import TopoMap

_F32_MAX = float(np.finfo(np.float32).max)
_F32_TINY = float(np.nextafter(np.float32(0), np.float32(1)))  # smallest float32 > 0


class RealtimeResult(NamedTuple):
    dtheta: float
    dp: float
    column: int
    novel: bool
    status: int


class RealtimeEstimator:
    """Compiled single-object estimator for a fixed map, U and sample count.

    Args:
      tmap: the learned map (compacted to its active columns internally);
        after :func:`stiffjax.add_curve`, build a new estimator.
      umbral: U in percent.
      n_samples: number of initial samples per call.
      order, norm, generator, extrapolate: as in :func:`stiffjax.estimate`; with
        ``extrapolate=False`` (default) a sample ΔF or a target above the
        map's learned range (``self.top``) is refused, with ``True`` it is
        allowed and flagged in ``status`` (``STATUS_SAMPLE_EXTRAPOLATED``,
        ``STATUS_TARGET_EXTRAPOLATED``).

    Calling it with ``(samples_dF, samples_dtheta, target_dF)`` returns a
    :class:`RealtimeResult` of Python scalars, equal to
    ``sj.estimate(tmap, samples_dF, samples_dtheta, target_dF, umbral,
    order=order, norm=norm, generator=generator, extrapolate=extrapolate)`` (same ``status``
    bits).  It refuses what :func:`stiffjax.estimate` refuses, with the same
    :class:`StiffjaxInputError` and message: samples that are not two
    ``[n_samples]`` vectors (the message names the expected count), a
    non-scalar target, non-finite or negative samples, a target that is not
    positive and finite, and (unless ``extrapolate``) samples or target above
    the learned range.  The checks are NumPy/Python checks on the host values
    (a shape compare and one vectorised bound test of the packed float32
    input, cheaper than a dispatch); only a failing call runs
    :func:`stiffjax.estimate`'s own validation to word the error.  The
    bound test sees the float32 values the compiled call gets, so an input
    within float32 rounding of a bound is judged as rounded (a target of
    ``top + 1e-9`` is ``top``: accepted, where :func:`stiffjax.estimate`
    refuses it).
    """

    def __init__(
        self,
        tmap: TopoMap,
        umbral: float = 10.0,
        *,
        n_samples: int = 3,
        order: int = 2,
        norm: str = "training",
        generator: str = "monotone",
        extrapolate: bool = False,
    ):
        validate_map(tmap)
        check_options(n_samples, order, norm, generator)
        V.check_scalar_range("umbral (percent)", umbral, lo=0.0)
        m = compact_map(tmap)
        n = n_samples
        self.n_samples = n
        self.order = order
        self.norm = norm
        self.generator = generator
        self.umbral = umbral
        self.extrapolate = bool(extrapolate)
        self.top = float(m.row_dF[-1])
        self._map = m

        def packed(x):
            e = estimate_unchecked(
                m,
                x[:n],
                x[n : 2 * n],
                x[2 * n],
                umbral,
                order=order,
                norm=norm,
                generator=generator,
            )
            return jnp.stack(
                [
                    e.dtheta,
                    e.dp,
                    e.column.astype(jnp.float32),
                    e.novel.astype(jnp.float32),
                    e.status.astype(jnp.float32),
                ]
            )

        self._call = (
            jax.jit(packed).lower(jax.ShapeDtypeStruct((2 * n + 1,), jnp.float32)).compile()
        )
        self._buf = np.empty(2 * n + 1, np.float32)
        # Accepted packed input: lo <= [dF, dtheta, target] <= hi, one vectorised test per call.
        # Finite and >= 0 everywhere, target > 0; dF and target <= top unless extrapolating.
        # NaN fails both comparisons and inf fails <= float32 max.
        f_hi = _F32_MAX if self.extrapolate else self.top
        self._lo = np.array([0.0] * (2 * n) + [_F32_TINY], np.float32)
        self._hi = np.array([f_hi] * n + [_F32_MAX] * n + [f_hi], np.float32)

    def _refuse(self, samples_dF, samples_dtheta, target_dF):
        """A call failed the fast checks: raise :func:`stiffjax.estimate`'s error for it.

        Returns only when ``estimate`` itself would accept the inputs (a value
        the float32 cast moves across a bound, e.g. a target of 1e-50, which
        becomes 0): the call then goes on and ``status`` tells.
        """
        n = self.n_samples
        if np.shape(samples_dF) != (n,) or np.shape(samples_dtheta) != (n,):
            hint = f"Pass one object's {n} samples (this estimator was built with n_samples={n})."
            V.check_ndim("samples_dF", samples_dF, 1, hint)
            V.check_ndim("samples_dtheta", samples_dtheta, 1, hint)
            V.check_same_shape("samples_dF", samples_dF, "samples_dtheta", samples_dtheta)
            k = np.shape(samples_dF)[0]
            V.fail(
                f"this RealtimeEstimator expects n_samples={n} samples of dF and of dtheta, got "
                f"{k}: "
                f"pass arrays of shape ({n},), or build RealtimeEstimator(tmap, ..., "
                f"n_samples={k})."
            )
        check_inputs(
            self._map,
            np.asarray(samples_dF),
            np.asarray(samples_dtheta),
            target_dF,
            self.umbral,
            order=self.order,
            norm=self.norm,
            generator=self.generator,
            extrapolate=self.extrapolate,
        )

    def __call__(self, samples_dF, samples_dtheta, target_dF) -> RealtimeResult:
        n = self.n_samples
        # Shapes: read off arrays directly (np.shape of a list converts it, ~1 µs): lists and
        # scalars-as-arrays take the slower second look, a wrong shape is refused by name.
        if (
            getattr(samples_dF, "shape", None) != (n,)
            or getattr(samples_dtheta, "shape", None) != (n,)
            or not isinstance(target_dF, (float, int))
            and np.ndim(target_dF) != 0
        ):
            samples_dF, samples_dtheta = np.asarray(samples_dF), np.asarray(samples_dtheta)
            if samples_dF.shape != (n,) or samples_dtheta.shape != (n,) or np.ndim(target_dF) != 0:
                self._refuse(samples_dF, samples_dtheta, target_dF)
        b = self._buf
        b[:n] = samples_dF
        b[n : 2 * n] = samples_dtheta
        b[2 * n] = target_dF
        if not ((self._lo <= b) & (b <= self._hi)).all():
            self._refuse(samples_dF, samples_dtheta, target_dF)
        out = np.asarray(self._call(b))
        return RealtimeResult(float(out[0]), float(out[1]), int(out[2]), bool(out[3]), int(out[4]))
