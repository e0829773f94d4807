"""Physics objects: pin beds whose stiffness comes from MuJoCo's contact solver.

A physics object is a bed of ``rows x cols`` spring-loaded pins pressed by
the platform's rounded pad (a sphere of radius ``pad_radius``).  No force
law is evaluated anywhere while it is pressed: every force is what MuJoCo's
passive elements and its contact solver (friction on, condim 3) produce,
and the platform reads it from the constraint force on its actuated joint
(what a joint torque sensor reads).

Every pin is a body on a slide joint along the press axis with a sphere head
(radius 1.2 mm, pitch 3 mm, 1 g) that only the pad touches (explicit contact
pairs, friction 0.5).  Its passive elements, all plain MuJoCo:

* the pin's joint spring ``k_pin`` and damper ``d_pin`` (``jnt_stiffness``,
  ``dof_damping``), resting at q = 0 (a spring preloaded to carry the pin's
  weight, ``qpos_spring = -m g_axis / k_pin``, is the same equation; the
  scene's gravity is off because nothing else would feel it:
  :func:`sims.scene.scene_xml`);
* a *layer* tendon on the pin joint alone, stiffness ``k_layer``, with a
  dead band ``[-1 m, gap]`` (``tendon_lengthspring``): a stiffer layer the
  pin meets after travelling ``gap``;
* an *arm* tendon ``q_pin - q_node`` of stiffness ``k_arm`` to an internal
  node (a slide joint with damper ``c_arm``, armature 1 g, weightless): a
  spring and damper in series, in parallel with the pin's spring, i.e. a
  standard linear solid;
* *coupling* tendons ``q_i - q_j`` of stiffness ``k_couple`` between grid
  neighbours: the shear of a foam, which drags pins next to the pad.

Every family uses the same model (one compiled program presses a mixed
batch); a family is a choice of which elements are on:

* ``foam``: pin springs + coupling.  The nonlinearity is geometric: the
  rounded pad engages more pins as it sinks (ring ``rho`` at depth
  ``R - sqrt(R^2 - rho^2)``), like a sphere on a Winkler foundation (F ~ δ²)
  until the pad covers the bed, then nearly linear.
* ``layered``: a soft layer (pin springs) on a stiffer one (layer tendons,
  ``k_layer / k_pin`` in ``layer_ratio``) behind per-pin gaps spread around
  ``gap_fraction`` of the nominal indentation: the stiffness rises in steps as
  the gaps close, an exponential-like curve.
* ``viscoelastic``: a standard linear solid per pin (arm ratio
  ``k_arm / k_pin`` in ``arm_ratio``, relaxation time ``c_arm / k_arm`` in
  ``relax_time``): the curve depends on the press speed, the force relaxes
  under a held displacement, and unloading shows hysteresis.  Its ground
  truth is the force after a hold of ``sims.scene.HOLD_S[VISCOELASTIC]`` (0.2 s, at
  least 5 relaxation times) at the target displacement.

Parameters are drawn from a ``jax.random`` key.  The pin stiffness scale of
an object is set from a *nominal* indentation ``delta_nominal`` (log-uniform
in ``delta_range``, mm at ``f_ref``) through the rigid-pad engagement
geometry, only to spread the draw over soft foam .. stiff rubber; the
simulated curve differs from that design estimate (contact compliance,
coupling, friction, pad and pin dynamics), and nothing downstream uses it
except the baselines' in/out-of-envelope grouping.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import numpy as np

from stiffjax.validate import StiffjaxInputError, family_names, is_concrete

from .types import PIN_FIELDS, PhysicsObjects

FAMILIES = ("foam", "layered", "viscoelastic")
# Family codes continue stiffjax.laws' (0 power, 1 exponential, 2 linear), so
# one code means one family across object sources.
FOAM, LAYERED, VISCOELASTIC = 3, 4, 5
CODES = {"foam": FOAM, "layered": LAYERED, "viscoelastic": VISCOELASTIC}

PITCH = 0.003  # pin spacing [m]
HEAD = 0.0012  # pin head radius [m]
PIN_MASS = 0.001  # [kg]
NODE_ARMATURE = 0.001  # inertia of the internal node of the arm [kg]
GRAVITY = 9.81
GRID_RANGE = (3, 9)  # odd pin counts per side: the pad's apex sits on the middle pin

# Parameter ranges of sample_beds (the defaults) and the hard limits a
# given object must respect (stable at the 1 ms step, see check_beds).
DEFAULT_RANGES = dict(
    f_ref=10.0,
    delta_range=(2.0, 12.0),  # nominal indentation at f_ref [mm]
    pad_radius=(0.008, 0.016),  # [m]
    spread=(0.0, 0.3),  # log-normal sigma of the pin stiffnesses around their scale
    damping_ratio=(0.05, 0.2),  # pin damping, fraction of critical (pin mass, own spring)
    couple_ratio=(0.05, 0.3),  # k_couple / k_scale
    layer_ratio=(3.0, 10.0),  # k_layer / k_pin (layered)
    gap_fraction=(0.25, 0.6),  # mean gap / delta_nominal (layered)
    arm_ratio=(0.5, 2.0),  # k_arm / k_pin (viscoelastic)
    relax_time=(0.005, 0.04),  # c_arm / k_arm [s] (viscoelastic)
)
K_MAX = 4000.0  # largest spring [N/m] on a 1 g pin the 1 ms step keeps stable (k dt^2 < 4 m)
PAD_LIMITS = (0.004, 0.03)  # pad radius [m]


def fail(msg: str):
    raise StiffjaxInputError(msg)


def is_physics(objs) -> bool:
    return isinstance(objs, PhysicsObjects)


# ---------------------------------------------------------------- geometry
def check_grid(grid) -> tuple[int, int]:
    try:
        rows, cols = (int(g) for g in grid)
    except (TypeError, ValueError):
        fail(f"grid must be a pair (rows, cols) of pin counts, got {grid!r}.")
    lo, hi = GRID_RANGE
    for g in (rows, cols):
        if not lo <= g <= hi or g % 2 == 0:
            fail(
                f"grid {grid!r}: pin counts per side must be odd integers in [{lo}, {hi}] (the "
                "pad's apex sits on the middle pin)."
            )
    return rows, cols


def pin_offsets(grid) -> np.ndarray:
    """``[pins, 2]`` lateral pin positions [m] around the middle pin, row-major."""
    rows, cols = check_grid(grid)
    i, j = np.meshgrid(np.arange(rows) - rows // 2, np.arange(cols) - cols // 2, indexing="ij")
    return PITCH * np.stack([i.ravel(), j.ravel()], 1).astype(np.float64)


def neighbour_pairs(grid) -> np.ndarray:
    """``[pairs, 2]`` pin indices of grid neighbours (right and down)."""
    rows, cols = check_grid(grid)
    idx = np.arange(rows * cols).reshape(rows, cols)
    right = np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1)
    down = np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], 1)
    return np.concatenate([right, down])


def engagement_depths(grid, pad_radius) -> np.ndarray:
    """Rigid-geometry pad travel at which each pin head is first touched [m] (design only)."""
    rho = np.linalg.norm(pin_offsets(grid), axis=1)
    r = np.asarray(pad_radius, np.float64)[..., None] + HEAD
    return np.where(rho < r, r - np.sqrt(np.maximum(r**2 - rho**2, 0.0)), np.inf)


# ---------------------------------------------------------------- objects
def _resolve_ranges(ranges) -> dict:
    bad = set(ranges) - set(DEFAULT_RANGES)
    if bad:
        fail(
            f"unknown physics-object range(s) {sorted(bad)}: choose from {sorted(DEFAULT_RANGES)}."
        )
    out = dict(DEFAULT_RANGES)
    out.update(ranges)
    f_ref = float(out["f_ref"])
    if not np.isfinite(f_ref) or f_ref <= 0:
        fail(f"f_ref must be a finite force > 0 [N], got {out['f_ref']!r}.")
    for name, v in out.items():
        if name == "f_ref":
            continue
        try:
            lo, hi = (float(x) for x in v)
        except (TypeError, ValueError):
            fail(f"{name} must be a (lo, hi) pair, got {v!r}.")
        lower = 0.0 if name == "spread" else np.nextafter(0, 1)
        if not (np.isfinite(lo) and np.isfinite(hi) and lower <= lo <= hi):
            fail(
                f"{name} must be finite with {lower:g} <= lo <= hi (lo > 0 unless spread), "
                f"got {v!r}."
            )
        out[name] = (lo, hi)
    lo, hi = out["pad_radius"]
    if lo < PAD_LIMITS[0] or hi > PAD_LIMITS[1]:
        fail(f"pad_radius {out['pad_radius']} m is outside [{PAD_LIMITS[0]}, {PAD_LIMITS[1]}] m.")
    return out


def _nominal_scale(grid, fam, delta_nominal, pad_radius, z, ratio_layer, gaps, f_ref):
    """Pin stiffness scale [N/m] that makes the rigid-pad design estimate of the relaxed force at
    ``delta_nominal`` equal ``f_ref`` (NumPy; a design rule for the draw, not the truth)."""
    e = engagement_depths(grid, pad_radius)  # [n, pins]
    d = delta_nominal[:, None] * 1e-3
    rel = np.exp(z)  # relative pin stiffness
    s = np.sum(rel * np.maximum(d - e, 0.0), axis=1)
    layered = fam == LAYERED
    s_layer = np.sum(rel * ratio_layer[:, None] * np.maximum(d - e - gaps, 0.0), axis=1)
    s = s + np.where(layered, s_layer, 0.0)
    return f_ref / s


def sample_beds(
    key, n: int, families: Sequence[str] = FAMILIES, *, grid=(5, 5), **ranges
) -> PhysicsObjects:
    """Draw ``n`` pin beds from ``key`` (families uniformly; see the module notes).

    Args:
      key: ``jax.random`` key; the same key gives the same objects.
      n: number of objects.
      families: names from :data:`FAMILIES`.
      grid: pins per side ``(rows, cols)`` (odd, 3..9).
      ranges: any of :data:`DEFAULT_RANGES` as ``(lo, hi)``, and ``f_ref``.

    Returns:
      :class:`PhysicsObjects` (NumPy float32 fields; pin fields ``[n, pins]``).

    Raises:
      StiffjaxInputError: unknown family or range, bad grid, or a range out of
        its limits.  A drawn spring above :data:`K_MAX` (the lognormal tail) is
        held at :data:`K_MAX`.
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        fail(f"n must be a positive integer number of objects, got {n!r}.")
    families = family_names(families)
    unknown = [f for f in families if f not in FAMILIES]
    if unknown or not families:
        fail(f"unknown physics-object families {unknown or families}: choose from {FAMILIES}.")
    grid = check_grid(grid)
    r = _resolve_ranges(ranges)
    pins = grid[0] * grid[1]
    ks = jax.random.split(key, 10)
    u = lambda k, shape=(n,): np.asarray(jax.random.uniform(k, shape), np.float64)  # noqa: E731

    def span(k, name, shape=(n,), log=False):
        lo, hi = r[name]
        x = u(k, shape)
        return np.exp(np.log(lo) + x * (np.log(hi) - np.log(lo))) if log else lo + x * (hi - lo)

    fam = np.asarray([CODES[f] for f in families], np.int32)[
        np.asarray(jax.random.randint(ks[0], (n,), 0, len(families)))
    ]
    delta = span(ks[1], "delta_range", log=True)
    pad = span(ks[2], "pad_radius")
    spread = span(ks[3], "spread")
    z = spread[:, None] * np.asarray(jax.random.normal(ks[4], (n, pins)), np.float64)
    zeta = span(ks[5], "damping_ratio")
    couple = span(ks[6], "couple_ratio")
    layer = span(ks[7], "layer_ratio")
    arm = span(ks[8], "arm_ratio")
    k9 = jax.random.split(ks[9], 2)
    tau = span(k9[0], "relax_time")
    gfrac = span(k9[1], "gap_fraction")
    # per-pin gaps spread +-30 % around the mean: the layer engages progressively
    g_u = u(jax.random.fold_in(key, 11), (n, pins))
    gaps = (gfrac * delta * 1e-3)[:, None] * (0.7 + 0.6 * g_u)
    return _assemble(grid, fam, delta, pad, z, zeta, couple, layer, arm, tau, gaps, r["f_ref"])


def _assemble(grid, fam, delta, pad, z, zeta, couple, layer, arm, tau, gaps, f_ref):
    scale = _nominal_scale(grid, fam, delta, pad, z, layer, gaps, f_ref)
    # a spring of the lognormal tail is held at the step's stability limit K_MAX (about one
    # layer spring in 10^5 pins at the default ranges), so every draw is a valid bed
    k_pin = np.minimum(scale[:, None] * np.exp(z), K_MAX)
    d_pin = 2.0 * zeta[:, None] * np.sqrt(k_pin * PIN_MASS)
    is_l, is_v = (fam == LAYERED)[:, None], (fam == VISCOELASTIC)[:, None]
    k_layer = np.minimum(np.where(is_l, layer[:, None] * k_pin, 0.0), K_MAX)
    gap = np.where(is_l, gaps, 1.0)  # 1 m: a dead band the pin never leaves
    k_arm = np.minimum(np.where(is_v, arm[:, None] * k_pin, 0.0), K_MAX)
    c_arm = np.where(is_v, tau[:, None] * k_arm, 1.0)  # an idle node keeps a small damper
    f32 = lambda a: np.asarray(a, np.float32)  # noqa: E731
    objs = PhysicsObjects(
        family=np.asarray(fam, np.int32),
        k_pin=f32(k_pin),
        d_pin=f32(d_pin),
        k_layer=f32(k_layer),
        gap=f32(gap),
        k_arm=f32(k_arm),
        c_arm=f32(c_arm),
        k_couple=f32(couple * scale),
        pad_radius=f32(pad),
        delta_nominal=f32(delta),
    )
    check_beds(objs, grid=grid)
    return objs


def training_objects(n: int, families: Sequence[str] = FAMILIES, *, grid=(5, 5), **ranges):
    """``n`` training beds spread evenly over :func:`sample_beds`' ranges (deterministic).

    Nominal indentation on a geometric grid from stiff to soft, families in
    turn, every other parameter swept by a low-discrepancy sequence (as
    :func:`stiffjax.laws.training_objects` does for the laws).
    """
    families = family_names(families)
    unknown = [f for f in families if f not in FAMILIES]
    if unknown or not families:
        fail(f"unknown physics-object families {unknown or families}: choose from {FAMILIES}.")
    if not isinstance(n, (int, np.integer)) or n < 2:
        fail(f"a learning set needs at least 2 objects, got {n!r}.")
    grid = check_grid(grid)
    r = _resolve_ranges(ranges)
    pins = grid[0] * grid[1]
    fam = np.array([CODES[families[i % len(families)]] for i in range(n)], np.int32)
    delta = np.geomspace(*r["delta_range"], n)

    def sweep(name, phase):
        lo, hi = r[name]
        return lo + ((np.arange(n) * 0.618034 + phase) % 1.0) * (hi - lo)

    spread = sweep("spread", 0.1)
    z = spread[:, None] * np.sin(np.arange(pins)[None, :] * 2.39996 + np.arange(n)[:, None])
    gaps = (sweep("gap_fraction", 0.5) * delta * 1e-3)[:, None] * (
        1.0 + 0.3 * np.cos(np.arange(pins) * 1.7)[None, :]
    )
    return _assemble(
        grid,
        fam,
        delta,
        sweep("pad_radius", 0.3),
        z,
        sweep("damping_ratio", 0.7),
        sweep("couple_ratio", 0.2),
        sweep("layer_ratio", 0.4),
        sweep("arm_ratio", 0.6),
        sweep("relax_time", 0.8),
        gaps,
        r["f_ref"],
    )


def check_beds(objs, name: str = "objs", grid=None) -> int:
    """Validate a batch of pin beds eagerly; return the batch size.

    Raises:
      StiffjaxInputError (a ValueError): not a :class:`PhysicsObjects`,
        inconsistent shapes, a pin count that is not the grid's, unknown
        family codes, non-positive or non-finite stiffness, damping or pad
        radius, negative layer/arm/coupling springs or gaps, or springs
        above :data:`K_MAX` (unstable at the 1 ms step).
    """
    if not isinstance(objs, PhysicsObjects):
        fail(
            f"{name} must be sims.PhysicsObjects (from sims.make_objects with physics "
            f"families {FAMILIES}), got {type(objs).__name__}."
        )
    fam = np.shape(objs.family)
    if len(fam) != 1 or fam[0] < 1:
        fail(f"{name}.family must be a non-empty [n] vector, got shape {fam}.")
    n = fam[0]
    pin_shapes = {np.shape(getattr(objs, f)) for f in PIN_FIELDS}
    if len(pin_shapes) != 1 or len(next(iter(pin_shapes))) != 2 or next(iter(pin_shapes))[0] != n:
        fail(
            f"{name} pin fields {PIN_FIELDS} must all be [n={n}, pins], got "
            f"{[np.shape(getattr(objs, f)) for f in PIN_FIELDS]}."
        )
    for f in ("k_couple", "pad_radius", "delta_nominal"):
        if np.shape(getattr(objs, f)) != (n,):
            fail(f"{name}.{f} must be [n={n}], got shape {np.shape(getattr(objs, f))}.")
    pins = next(iter(pin_shapes))[1]
    if grid is not None:
        rows, cols = check_grid(grid)
        if pins != rows * cols:
            fail(
                f"{name} has {pins} pins per object but the platform's bed is {rows} x {cols} = "
                f"{rows * cols}: draw them with grid=({rows}, {cols})."
            )
    if not is_concrete(objs):
        return int(n)
    v = {f: np.asarray(getattr(objs, f), np.float64) for f in objs._fields}
    bad_fam = ~np.isin(v["family"], list(CODES.values()))
    if np.any(bad_fam):
        fail(f"{name}.family must hold {CODES} codes, got {np.unique(v['family'][bad_fam])}.")

    def refuse(field, mask, what):
        if np.any(mask):
            idx = np.argwhere(mask)[0]
            val = v[field][tuple(idx)]
            fail(f"{name}.{field}{list(idx)} = {val!r}: {what}.")

    for f in objs._fields:
        refuse(f, ~np.isfinite(v[f]), "parameters must be finite")
    refuse(
        "k_pin",
        v["k_pin"] <= 0,
        "pin stiffness must be > 0 (a pin with no spring has no rest position to press against)",
    )
    refuse("d_pin", v["d_pin"] < 0, "damping must be >= 0")
    refuse("c_arm", v["c_arm"] <= 0, "the arm node's damping must be > 0")
    for f in ("k_layer", "k_arm", "gap"):
        refuse(f, v[f] < 0, "must be >= 0")
    refuse("k_couple", v["k_couple"] < 0, "must be >= 0")
    for f in ("k_pin", "k_layer", "k_arm"):
        refuse(
            f,
            v[f] > K_MAX,
            f"springs above {K_MAX:g} N/m on a {PIN_MASS * 1e3:g} g pin are "
            "unstable at the 1 ms step: use a softer object",
        )
    refuse("k_couple", v["k_couple"] > K_MAX, f"must be <= {K_MAX:g} N/m")
    lo, hi = PAD_LIMITS
    refuse(
        "pad_radius",
        (v["pad_radius"] < lo) | (v["pad_radius"] > hi),
        f"the pad radius must be in [{lo}, {hi}] m",
    )
    return int(n)
