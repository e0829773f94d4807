"""Input checks at the public boundary.

Called eagerly with concrete arrays, the public functions check values here
and raise :class:`StiffjaxInputError` with a message that says what to fix.
Under ``jit``/``vmap`` the values are tracers: only shapes are checked, and
the functions report problems through their ``status`` field instead.
"""

from __future__ import annotations

import operator

import jax
import numpy as np


class StiffjaxInputError(ValueError):
    """Bad input to a stiffjax function; the message says what to fix."""


def is_concrete(*xs) -> bool:
    """True when no argument is a JAX tracer (values can be inspected)."""
    for x in jax.tree_util.tree_leaves(xs):
        if isinstance(x, jax.core.Tracer):
            return False
    return True


def fail(msg: str):
    raise StiffjaxInputError(msg)


def check_ndim(name: str, x, ndim: int, hint: str = ""):
    if np.ndim(x) != ndim:
        fail(f"{name} must have {ndim} dimension(s), got shape {np.shape(x)}. {hint}".strip())


def check_same_shape(name_a: str, a, name_b: str, b):
    if np.shape(a) != np.shape(b):
        fail(
            f"{name_a} and {name_b} must have the same shape, got {np.shape(a)} and {np.shape(b)}."
        )


def check_finite_nonneg(name: str, x):
    x = np.asarray(x)
    if not np.all(np.isfinite(x)):
        bad = np.argwhere(~np.isfinite(x))[0].tolist()
        fail(
            f"{name} has a non-finite value at index {bad}: remove NaN/inf "
            "readings (a sensor dropout?) before estimating."
        )
    if np.any(x < 0):
        bad = np.argwhere(x < 0)[0].tolist()
        fail(
            f"{name} has a negative value {x[tuple(bad)]!r} at index {bad}: "
            "increments are measured from first contact and must be >= 0."
        )


def check_increasing_curves(name_dF: str, dF, name_dt: str, dt):
    """Each row must be a press: Δθ strictly increasing, ΔF non-decreasing and rising."""
    dF = np.atleast_2d(np.asarray(dF))
    dt = np.atleast_2d(np.asarray(dt))
    fix = (
        "A learning curve must be a press: force rising with displacement. Sort the points by "
        "displacement and drop repeated or unloading readings."
    )
    d = np.diff(dt, axis=-1)
    if np.any(d <= 0):
        obj, pt = np.argwhere(d <= 0)[0].tolist()
        fail(
            f"{name_dt}: curve {obj} is not strictly increasing between points {pt} and {pt + 1} "
            f"({dt[obj, pt]!r} -> {dt[obj, pt + 1]!r}). {fix}"
        )
    d = np.diff(dF, axis=-1)
    if np.any(d < 0):
        obj, pt = np.argwhere(d < 0)[0].tolist()
        fail(
            f"{name_dF}: force of curve {obj} decreases between points {pt} and {pt + 1} "
            f"({dF[obj, pt]!r} -> {dF[obj, pt + 1]!r}) while displacement increases. {fix}"
        )
    flat = dF[:, -1] <= dF[:, 0]
    if np.any(flat):
        obj = int(np.argwhere(flat)[0][0])
        fail(
            f"{name_dF}: curve {obj} has no force increase at all ({dF[obj, 0]!r} .. "
            f"{dF[obj, -1]!r}). {fix}"
        )


def check_scalar_range(name: str, x, lo=None, hi=None, lo_open=False):
    v = np.asarray(x)
    if not np.all(np.isfinite(v)):
        fail(f"{name} must be finite, got {x!r}.")
    if lo is not None and (np.any(v <= lo) if lo_open else np.any(v < lo)):
        fail(f"{name} must be {'>' if lo_open else '>='} {lo}, got {x!r}.")
    if hi is not None and np.any(v > hi):
        fail(f"{name} must be <= {hi}, got {x!r}.")


def check_count(name: str, n, lo: int = 1) -> int:
    """``n`` as a Python int >= ``lo``: an integer count (a bool is not one), else an error."""
    if isinstance(n, (bool, np.bool_)) or np.asarray(n).dtype == bool:
        fail(f"{name} must be an integer count >= {lo}, got the bool {bool(n)}.")
    try:
        n = operator.index(n)  # a Python or NumPy/JAX integer
    except TypeError:
        fail(f"{name} must be an integer count >= {lo}, got {n!r}.")
    if n < lo:
        fail(f"{name} must be an integer count >= {lo}, got {n}.")
    return n


def family_names(families, name: str = "families") -> tuple:
    """``families`` as a tuple of names; a bare string (whose letters would be read as
    names) is refused with the tuple to pass instead."""
    if isinstance(families, str):
        fail(
            f"{name} must be a sequence of family names, e.g. ({families!r},), got the string "
            f"{families!r} (read as the names {list(families)!r})."
        )
    return tuple(families)


def check_umbral(umbral, hint: str = "") -> None:
    """U: one number (percent) per call, and where concrete, finite and >= 0."""
    if np.ndim(umbral) != 0:
        fail(f"umbral must be a scalar U in percent, got shape {np.shape(umbral)}. {hint}".strip())
    if is_concrete(umbral):
        check_scalar_range("umbral (percent)", umbral, lo=0.0)
