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
from .estimator import UMBRAL_NORMS, estimate_unchecked
from .topomap import compact_map, validate_map
from .types import TopoMap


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
      order, norm: as in :func:`stiffjax.estimate`.

    Calling it with ``(samples_dF, samples_dtheta, target_dF)`` returns a
    :class:`RealtimeResult` of Python scalars; non-finite or negative input
    raises :class:`StiffjaxInputError` (a cheap NumPy check on n values).
    """

    def __init__(self, tmap: TopoMap, umbral: float = 10.0, *, n_samples: int = 3, order: int = 2,
                 norm: str = "training"):
        validate_map(tmap)
        if norm not in UMBRAL_NORMS:
            V.fail(f"unknown umbral norm {norm!r}: use one of {UMBRAL_NORMS}.")
        if not 1 <= order <= n_samples or n_samples < 2:
            V.fail(f"need n_samples >= 2 and 1 <= order <= n_samples, got {n_samples}, {order}.")
        V.check_scalar_range("umbral (percent)", umbral, lo=0.0)
        m = compact_map(tmap)
        n = n_samples
        self.n_samples = n
        self.top = float(m.row_dF[-1])

        def packed(x):
            e = estimate_unchecked(m, x[:n], x[n:2 * n], x[2 * n], umbral, order=order, norm=norm)
            return jnp.stack([e.dtheta, e.dp, e.column.astype(jnp.float32), e.novel.astype(jnp.float32),
                              e.status.astype(jnp.float32)])

        self._call = jax.jit(packed).lower(jax.ShapeDtypeStruct((2 * n + 1,), jnp.float32)).compile()
        self._buf = np.empty(2 * n + 1, np.float32)

    def __call__(self, samples_dF, samples_dtheta, target_dF) -> RealtimeResult:
        n = self.n_samples
        b = self._buf
        b[:n] = samples_dF
        b[n:2 * n] = samples_dtheta
        b[2 * n] = target_dF
        if not np.isfinite(b).all() or (b < 0).any() or b[2 * n] <= 0:
            V.fail("samples and target must be finite and >= 0 (target > 0): "
                   f"got dF={b[:n].tolist()}, dtheta={b[n:2 * n].tolist()}, target={float(b[2 * n])}.")
        out = np.asarray(self._call(b))
        return RealtimeResult(float(out[0]), float(out[1]), int(out[2]), bool(out[3]), int(out[4]))
