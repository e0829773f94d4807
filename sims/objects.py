"""Objects with nonlinear stiffness for the simulated platforms.

Two sources, chosen by family name in :func:`make_objects`: the law
families below, and the physics families of :mod:`sims.physical` (``foam``,
``layered``, ``viscoelastic``: pin beds whose stiffness comes from MuJoCo's
contact solver and passive elements).

The laws are those of :mod:`stiffjax.laws` (power / "potential"
``F = k δ^n``, exponential ``F = a (e^{bδ} - 1)``, linear ``F = k δ``), with
the deformation δ in mm and F in N; the platforms apply them to their object
joint every step.  Parameters are batched arrays (one entry per object),
drawn from a ``jax.random`` key over ranges from soft foam (12 mm at 10 N) to
stiff rubber (2 mm at 10 N).
"""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np

from stiffjax import laws
from stiffjax.laws import EXPONENTIAL, Objects
from stiffjax.validate import StiffjaxInputError, family_names, is_concrete

from . import physical


def fail(msg: str):
    raise StiffjaxInputError(msg)


ALL_FAMILIES = laws.FAMILIES + physical.FAMILIES


def object_source(families: Sequence[str]) -> str:
    """``"law"`` or ``"physics"``: the source of a set of family names.

    Raises:
      StiffjaxInputError: an unknown name, no names, or names of both sources
        (they run on different models and cannot share one batch).
    """
    families = tuple(families)
    unknown = [f for f in families if f not in ALL_FAMILIES]
    if unknown or not families:
        fail(
            f"unknown object families {unknown or list(families)}: choose law families "
            f"{laws.FAMILIES} or physics families {physical.FAMILIES}."
        )
    phys = {f in physical.FAMILIES for f in families}
    if len(phys) > 1:
        fail(
            f"families {list(families)} mix law and physics objects: they run on different "
            "models, so draw (and press) each source in its own batch."
        )
    return "physics" if phys.pop() else "law"


def make_objects(key, n: int, families: Sequence[str] = ("power", "exponential"), **ranges):
    """Draw ``n`` objects from a key.

    Law families wrap :func:`stiffjax.laws.sample_objects`; physics families
    (``"foam"``, ``"layered"``, ``"viscoelastic"``) draw pin beds with
    :func:`sims.physical.sample_beds` (press them on
    ``sims.load(name, objects="physics")``).

    Args:
      key: ``jax.random`` key; the same key gives the same objects.
      n: number of objects.
      families: names from ``("power", "exponential", "linear")`` or from
        ``("foam", "layered", "viscoelastic")`` (not both).
      ranges: law families: ``f_ref``, ``delta_range`` (mm at ``f_ref``),
        ``power_n``, ``exp_curvature``, as in
        :func:`stiffjax.laws.sample_objects`; physics families: ``grid`` and
        the ranges of :data:`sims.physical.DEFAULT_RANGES`.

    Returns:
      :class:`stiffjax.laws.Objects` or :class:`sims.types.PhysicsObjects`
      with ``[n]`` leading axes.
    """
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        fail(f"n must be a positive integer number of objects, got {n!r}.")
    families = family_names(families)
    if object_source(families) == "physics":
        return physical.sample_beds(key, int(n), tuple(families), **ranges)
    return laws.sample_objects(key, int(n), families, **ranges)


def stiffness(objs: Objects, delta):
    """Local stiffness dF/dδ [N/mm] of each object at deformation ``delta`` [mm]."""
    delta = jnp.maximum(jnp.asarray(delta, jnp.float32), 0.0)
    is_exp = objs.family == EXPONENTIAL
    n = jnp.where(is_exp, 1.0, objs.p2)
    # power: k n δ^(n-1) (at δ -> 0 for n < 1 this diverges; n >= 1 here)
    power = objs.p1 * n * jnp.where(delta > 0, delta, 1e-12) ** (n - 1.0)
    expo = (
        objs.p1 * jnp.where(is_exp, objs.p2, 0.0) * jnp.exp(jnp.where(is_exp, objs.p2, 0.0) * delta)
    )
    return jnp.where(is_exp, expo, power)


def check_objects(objs, name: str = "objs") -> int:
    """Validate a batch of objects eagerly; return the batch size.

    Raises:
      StiffjaxInputError (a ValueError): not an Objects pytree, fields not
        ``[n]`` vectors of one length, unknown family codes, non-positive or
        non-finite stiffness parameters.
    """
    if not isinstance(objs, Objects):
        fail(
            f"{name} must be a stiffjax.laws.Objects batch (from sims.make_objects), got "
            f"{type(objs).__name__}."
        )
    shapes = {np.shape(x) for x in objs}
    if len(shapes) != 1 or len(next(iter(shapes))) != 1:
        fail(
            f"{name} fields must be 1-D arrays of one length [n_objects], got shapes "
            f"{[np.shape(x) for x in objs]}: pass a batch, e.g. sims.make_objects(key, n)."
        )
    n = next(iter(shapes))[0]
    if n < 1:
        fail(f"{name} is an empty batch.")
    if is_concrete(objs):
        fam = np.asarray(objs.family)
        if np.any((fam < 0) | (fam > 2)):
            fail(
                f"{name}.family must hold 0 (power), 1 (exponential) or 2 (linear), got "
                f"{np.unique(fam)}."
            )
        for field in ("p1", "p2"):
            v = np.asarray(getattr(objs, field))
            if not np.all(np.isfinite(v)) or np.any(v <= 0):
                i = int(np.argmax(~np.isfinite(v) | (v <= 0)))
                fail(
                    f"{name}.{field}[{i}] = {v[i]!r}: stiffness parameters must be finite and "
                    "positive "
                    "(k or a > 0, n or b > 0); a non-positive stiffness has no force law to press."
                )
    return int(n)
