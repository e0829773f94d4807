"""A low-latency entry point for a robot's control loop (one object at a time).

:class:`RealtimeEstimator` keeps the map in host buffers and estimates one
object per call with :mod:`stiffjax.host_estimator`'s scalar loops compiled
by numba (``pip install stiffjax[realtime]``): host arrays in, Python scalars
out, no XLA dispatch, a few microseconds a call.  :meth:`~RealtimeEstimator.add_curve`
learns a novel object in place (its press checked, resampled and written as
one more column by one compiled call), so the map grows inside the loop.

Without numba it falls back to ``backend="xla"``: one ahead-of-time compiled
XLA call with the map baked in (one packed vector each way, about a hundred
microseconds on a small CPU), where ``add_curve`` recompiles.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import host_estimator, validate
from .estimator import check_inputs, check_options, estimate_unchecked
from .topomap import check_map_values
from .types import TopoMap

BACKENDS = ("auto", "numba", "python", "xla")
_ND = np.ndarray
_F64 = np.dtype(np.float64)


class RealtimeResult(NamedTuple):
    dtheta: float
    dp: float
    column: int
    novel: bool
    status: int


def check_curve(curve_dF, curve_dtheta) -> None:
    """The checks :func:`stiffjax.add_curve` makes on one press, with its messages."""
    validate.check_ndim("curve_dF", curve_dF, 1, "Pass one curve: [points].")
    validate.check_same_shape("curve_dF", curve_dF, "curve_dtheta", curve_dtheta)
    if np.shape(curve_dF)[-1] < 2:
        validate.fail(f"curve_dF: a curve needs at least 2 points, got {np.shape(curve_dF)[-1]}.")
    validate.check_finite_nonneg("curve_dF", curve_dF)
    validate.check_finite_nonneg("curve_dtheta", curve_dtheta)
    validate.check_increasing_curves("curve_dF", curve_dF, "curve_dtheta", curve_dtheta)


class RealtimeEstimator:
    """Single-object estimator for a map, U and sample count, for a control loop.

    Args:
      tmap: the learned map (its active columns are copied to host buffers of
        the map's capacity; free columns are room for :meth:`add_curve`).  A
        map holding NaN, inf or a negative cell in an active column, or a
        damaged row grid or gap, is refused
        (:func:`stiffjax.topomap.check_map_values`).
      umbral: U in percent.
      n_samples: number of initial samples per call.
      order, norm, generator, extrapolate: as in :func:`stiffjax.estimate`; with
        ``extrapolate=False`` (default) a sample ΔF or a target above the
        map's learned range (``self.top``) is refused, with ``True`` it is
        allowed and flagged in ``status`` (``Status.SAMPLE_EXTRAPOLATED``,
        ``Status.TARGET_EXTRAPOLATED``).
      backend: ``"numba"`` (:mod:`stiffjax.host_estimator` compiled; its first
        build takes seconds and is cached on disk), ``"xla"`` (one compiled
        XLA call), ``"python"`` (the numba code run as Python: a slow
        reference), or ``"auto"`` (default): numba if it is installed, else xla.

    Calling it with ``(samples_dF, samples_dtheta, target_dF)`` returns a
    :class:`RealtimeResult` of Python scalars, equal (to float32 rounding) to
    ``sj.estimate(tmap, samples_dF, samples_dtheta, target_dF, umbral,
    order=order, norm=norm, generator=generator, extrapolate=extrapolate)``, same
    ``status`` bits, where ``tmap`` is the map with every :meth:`add_curve` so
    far (:meth:`to_map`).  It refuses what :func:`stiffjax.estimate` refuses,
    with the same :class:`StiffjaxInputError` and message: samples that are
    not two ``[n_samples]`` vectors (the message names the expected count), a
    non-scalar target, non-finite or negative samples, a target that is not
    positive and finite, and (unless ``extrapolate``) samples or target above
    the learned range.  The fast test runs on the float32 values the
    estimate computes with (a shape compare in Python, the bound test inside
    the compiled call); only a failing call runs :func:`stiffjax.estimate`'s
    own validation to word the error.  An input within float32 rounding of a
    bound is judged as rounded (a target of ``top + 1e-9`` is ``top``:
    accepted, where :func:`stiffjax.estimate` refuses it).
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
        backend: str = "auto",
    ):
        check_map_values(tmap)
        check_options(n_samples, order, norm, generator)
        validate.check_umbral(umbral)
        if backend not in BACKENDS:
            validate.fail(f"unknown backend {backend!r}: use one of {BACKENDS}.")
        if backend == "auto":
            backend = "numba" if host_estimator.numba_available() else "xla"
        if backend == "numba" and not host_estimator.numba_available():
            validate.fail(
                "backend='numba' needs numba: pip install 'stiffjax[realtime]', or pass "
                "backend='xla'."
            )
        self.backend = backend
        self.n_samples = n = int(n_samples)
        self.order = order
        self.norm = norm
        self.generator = generator
        self.umbral = umbral
        self.extrapolate = bool(extrapolate)
        self._shape = (n,)

        # Host buffers: the active columns first, in map order; free capacity after them.
        z = np.asarray(tmap.z, np.float32)
        active = np.flatnonzero(np.asarray(tmap.active))
        self._rows, self._capacity = z.shape
        self._size = len(active)
        self._z = np.zeros(z.shape, np.float32)
        self._z[:, : self._size] = z[:, active]
        self._col_mean = np.zeros(self._capacity, np.float32)
        self._col_mean[: self._size] = np.asarray(tmap.col_mean, np.float32)[active]
        # the column each buffer slot holds in the map's numbering (added ones: its free slots)
        free = np.setdiff1d(np.arange(self._capacity), active)
        self._numbers = np.concatenate([active, free]).astype(np.int64)
        self._identity = bool(np.array_equal(self._numbers, np.arange(self._capacity)))
        self._map = tmap
        self._added = 0
        row_dF = np.array(tmap.row_dF, np.float32)  # (a writable copy: numba takes no read-only)
        self._row_dF = row_dF
        self.top = float(row_dF[-1])
        meta = np.zeros(host_estimator.META_LEN)
        meta[host_estimator.M_STEP] = float(
            row_dF[1] - row_dF[0]
        )  # float32 difference, as row_coords
        meta[host_estimator.M_TOP] = self.top
        meta[host_estimator.M_GAP] = float(np.float32(tmap.gap))
        meta[host_estimator.M_GAP_DTHETA] = float(np.float32(tmap.gap_dtheta))
        meta[host_estimator.M_UMBRAL] = float(np.float32(umbral))
        meta[host_estimator.M_F_HI] = host_estimator.F32_MAX if self.extrapolate else self.top
        meta[host_estimator.M_SIZE] = self._size
        meta[host_estimator.M_ORDER] = order
        meta[host_estimator.M_NORM] = host_estimator.NORM_CODES[norm]
        meta[host_estimator.M_GENERATOR] = host_estimator.GENERATOR_CODES[generator]
        self._meta = meta
        fns = host_estimator.compiled() if backend == "numba" else host_estimator
        self._learn = fns.learn_column
        if backend == "xla":
            self._build_xla()
        else:
            self._kernel = fns.estimate_one
            x = np.full(n, 0.5 * self.top)
            self._kernel(self._z, self._col_mean, self._meta, x, x, 0.5 * self.top)

    # ------------------------------------------------------------ state
    @property
    def size(self) -> int:
        """Number of learned columns (grows with :meth:`add_curve`)."""
        return self._size

    @property
    def capacity(self) -> int:
        return self._capacity

    def to_map(self) -> TopoMap:
        """The map this estimator holds: the one given, with every :meth:`add_curve` since."""
        m = self._map
        if not self._added:
            return m
        k0 = self._size - self._added
        slots = self._numbers[k0 : self._size]
        z = np.asarray(m.z, np.float32).copy()
        z[:, slots] = self._z[:, k0 : self._size]
        col_mean = np.asarray(m.col_mean, np.float32).copy()
        col_mean[slots] = self._col_mean[k0 : self._size]
        active = np.asarray(m.active).copy()
        active[slots] = True
        return m._replace(
            z=jnp.asarray(z),
            active=jnp.asarray(active),
            size=jnp.asarray(int(m.size) + self._added, jnp.int32),
            col_mean=jnp.asarray(col_mean),
        )

    def add_curve(self, curve_dF, curve_dtheta, extrapolate: bool = False) -> int:
        """Learn a novel object in place: its full press becomes a new column.

        Same checks, errors and column as :func:`stiffjax.add_curve` (the map's
        next free slot); the next call already reads the new column.  With the
        numba backend this is one compiled call (the checks, the resample, the
        column write: microseconds); with ``backend="xla"`` the call is then
        recompiled.

        Returns:
          The new column's number (as ``column`` of a later result reports it).

        Raises:
          StiffjaxInputError: bad curve, curve short of the range, map full.
        """
        validate.check_ndim("curve_dF", curve_dF, 1, "Pass one curve: [points].")
        validate.check_same_shape("curve_dF", curve_dF, "curve_dtheta", curve_dtheta)
        a = np.asarray(curve_dF, np.float64)
        b = np.asarray(curve_dtheta, np.float64)
        k = self._size
        code = self._learn(self._z, self._col_mean, self._meta, self._row_dF, a, b, extrapolate)
        if code == host_estimator.BAD_CURVE:
            check_curve(curve_dF, curve_dtheta)
            validate.fail("curve refused: not a press of increasing force and displacement.")
        if code == host_estimator.FULL:
            validate.fail(
                f"the map is full (capacity {self._capacity}): learn it again with a larger "
                "capacity "
                "or raise the umbral U so fewer objects are added."
            )
        if code == host_estimator.SHORT:
            validate.fail(
                f"curve_dF stops at {float(np.max(curve_dF)):.4g}, short of the learned range "
                f"{self.top:.4g}: press the object through the whole range, or pass "
                "extrapolate=True."
            )
        self._size = k + 1
        self._added += 1
        if self.backend == "xla":
            self._build_xla()
        return int(self._numbers[k])

    # ------------------------------------------------------------ estimate
    def _build_xla(self):
        n = self.n_samples
        z = jnp.asarray(self._z[:, : self._size])
        m = self._map._replace(
            z=z,
            active=jnp.ones(self._size, bool),
            size=jnp.asarray(self._size, jnp.int32),
            col_mean=jnp.asarray(self._col_mean[: self._size]),
        )
        order, norm, generator, umbral = self.order, self.norm, self.generator, self.umbral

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

        self._xla = jax.jit(packed).lower(jax.ShapeDtypeStruct((2 * n + 1,), jnp.float32)).compile()
        self._buf = np.empty(2 * n + 1, np.float32)
        f_hi = self._meta[host_estimator.M_F_HI]
        self._lo = np.array([0.0] * (2 * n) + [host_estimator.F32_TINY], np.float32)
        self._hi = np.array([f_hi] * n + [host_estimator.F32_MAX] * n + [f_hi], np.float32)

    def _refuse(self, samples_dF, samples_dtheta, target_dF):
        """A call failed the fast checks: raise :func:`stiffjax.estimate`'s error for it.

        Returns only when ``estimate`` itself would accept the inputs (a value
        the float32 cast moves across a bound, e.g. a target of 1e-50, which
        becomes 0): the call then goes on and ``status`` tells.
        """
        n = self.n_samples
        if np.shape(samples_dF) != (n,) or np.shape(samples_dtheta) != (n,):
            hint = f"Pass one object's {n} samples (this estimator was built with n_samples={n})."
            validate.check_ndim("samples_dF", samples_dF, 1, hint)
            validate.check_ndim("samples_dtheta", samples_dtheta, 1, hint)
            validate.check_same_shape("samples_dF", samples_dF, "samples_dtheta", samples_dtheta)
            k = np.shape(samples_dF)[0]
            validate.fail(
                f"this RealtimeEstimator expects n_samples={n} samples of dF and of dtheta, got "
                f"{k}: "
                f"pass arrays of shape ({n},), or build RealtimeEstimator(tmap, ..., "
                f"n_samples={k})."
            )
        # (estimate's value checks read only the map's row range: any map with those rows)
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
        a, b, t = samples_dF, samples_dtheta, target_dF
        # Shapes: read off float64 vectors directly (np.shape of a list converts it, ~1 µs);
        # anything else takes the slower second look, a wrong shape is refused by name.
        if not (
            type(a) is _ND
            and type(b) is _ND
            and a.dtype is _F64
            and b.dtype is _F64
            and a.shape == self._shape
            and b.shape == self._shape
        ):
            a, b = np.asarray(a), np.asarray(b)
            if a.shape != self._shape or b.shape != self._shape:
                self._refuse(a, b, t)
            a, b = a.astype(np.float64, copy=False), b.astype(np.float64, copy=False)
        if type(t) is not float:
            if np.ndim(t) != 0:
                self._refuse(a, b, t)
            t = float(t)
        if self.backend == "xla":
            return self._call_xla(a, b, t)
        ok, dtheta, dp, j, novel, status = self._kernel(
            self._z, self._col_mean, self._meta, a, b, t
        )
        if not ok:
            self._refuse(a, b, t)
        if not self._identity:
            j = self._numbers[j]
        if self.backend == "python":  # (numba returns Python scalars)
            dtheta, dp, j, novel, status = (
                float(dtheta),
                float(dp),
                int(j),
                bool(novel),
                int(status),
            )
        return RealtimeResult(dtheta, dp, j, novel, status)

    def _call_xla(self, a, b, t) -> RealtimeResult:
        n = self.n_samples
        buf = self._buf
        buf[:n] = a
        buf[n : 2 * n] = b
        buf[2 * n] = t
        if not ((self._lo <= buf) & (buf <= self._hi)).all():
            self._refuse(a, b, t)
        out = np.asarray(self._xla(buf))
        j = int(out[2])
        if not self._identity:
            j = int(self._numbers[j])
        return RealtimeResult(float(out[0]), float(out[1]), j, bool(out[3]), int(out[4]))
