"""Public acquisition API: learning curves, initial samples, ground truth, reach.

Every call runs the whole batch through the platform's one compiled press
program (:mod:`sims.program`): one ``jit`` of ``lax.map(vmap(...))`` with
``lax.scan`` over time steps, compiled once per platform and batch shape.
Every function takes ``chunk`` (objects per vmap) and ``batch`` (objects per
compiled call, see :func:`sims.program.run`): a caller that passes one
``batch`` to all its calls (a sweep) compiles the press program once, for
learning curves, acquisitions and reaches alike.

Conventions (the estimator's, Section 3.1):

* forces are **increments above the first-contact force** F_0, which is the
  platform's ``contact_force`` (0.05 N by default) by definition: first
  contact is the reading crossing it.  ``max_force``, ``levels``,
  ``target_force`` and the returned ``dF`` / reached forces are all ΔF [N];
  the absolute force is ΔF + ``plat.contact_force``;
* displacements are increments Δθ from the first-contact position θ_0, in the
  platform's unit (gripper: mm of closing; finger: degrees of hinge angle).

Default sensors: the acquisitions a robot makes through its tactile sensor
(:func:`learning_curves`, :func:`acquire_samples`) read through
``stiffjax.SensorModel()`` (a small force sensor: 10 mN noise, 5 mN
resolution, 25 N saturation); :func:`ground_truth` and :func:`reach` measure
the physics itself (true contact force, ``IDEAL`` contact detection).

Physics objects (pin beds of :mod:`sims.physical`, on a platform loaded
with ``objects="physics"``) go through the same functions.  Their ground
truth is found by settled reaches alone (:func:`ground_truth`): a secant
search on the settled force, started from the press's own crossing, until
the settled force is within ``truth_rtol`` (0.1 %) of ΔF_T; a viscoelastic
object's reach holds its target for its family's hold (0.2 s) before it may
settle, so its truth is the displacement whose force *after that hold* is
ΔF_T.  An object whose search does not converge is flagged unreachable
(NaN), never given a made-up number.

These functions are eager wrappers (they validate concrete inputs and raise
``ValueError`` with a message saying what to fix); compose jit/vmap with
:func:`sims.program.run` if you need to.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from stiffjax.laws import Objects
from stiffjax.sampling import force_levels
from stiffjax.sensor import IDEAL, SensorModel, check_sensor
from stiffjax.types import PositionPolicy, Stream

from . import program
from .checks import (  # noqa: F401 -- the checks every acquisition makes
    SENSING,
    _check_choice,
    _check_force_top,
    _check_objects_for,
    _check_platform,
    _check_stiffness,
    _key,
    _sensing,
    _stiffness_at_force,
    _unreachable,
)
from .objects import fail
from .platforms import Platform
from .search import ALONE, CONTACT_JOB_TRUTH, JOB_FIRST, SEARCH_FIRST, SearchSpec, first_from
from .settled import (
    TRUTH_REACHES,
    TRUTH_RTOL,
    contact_search,
    object_keys,
    search_contacts,
    settled_truth,
)
from .types import Acquisition

DEFAULT_SENSOR = SensorModel()
ENGINES = ("mjx", "c")  # learning_curves(engine=...): the press program, or MuJoCo C


_CONTACTS: dict = {}  # (platform, object's parameters) -> contact point


def contact_points(plat: Platform, objs, *, chunk=None, batch=None):
    """Each physics object's contact point θ_0 [API units from the start pose].

    The position whose *settled* force is the contact force F_0 (the
    definition of first contact), found by settled reaches from the start
    pose (where the pad touches the bed at zero force) with the secant search
    of :func:`sims.settled.settled_truth` to :data:`sims.settled.CONTACT_RTOL`.
    Every press and reach of an object measures Δθ from it, whatever its speed
    or sensing.
    Computed once per platform and object (cached by parameters).

    Returns:
      ``[n]`` float64 contact points (NaN where the search did not converge).
    """
    _check_objects_for(plat, objs)
    rows, missing, idx = _missing_contacts(plat, objs)
    if missing:
        sub = jax.tree_util.tree_map(lambda a: np.asarray(a)[idx], objs)
        if plat.schedule == "pool":  # the search in the slots (sims.search)
            x, _ = _search(
                plat, sub, theta0=np.zeros(len(idx)), offset=float(plat.contact_force),
                chunk=chunk, batch=batch, **contact_search(plat, len(idx)),
            )  # fmt: skip
        else:
            x = search_contacts(
                plat, sub, lambda o, x: _reach(plat, o, x, chunk, batch, theta0=np.zeros(len(x)))
            )
        _keep_contacts(missing, x)
    return np.array([_CONTACTS[r] for r in rows], np.float64)


def _missing_contacts(plat: Platform, objs):
    """``(rows, missing, idx)``: each object's cache key, the distinct keys not cached yet and
    the first object of each."""
    rows = [(id(plat), k) for k in object_keys(objs)]
    first: dict = {}
    for i, r in enumerate(rows):
        first.setdefault(r, i)
    missing = [r for r in first if r not in _CONTACTS]
    return rows, missing, np.array([first[r] for r in missing], np.int64)


def _first_rows(rows, searching):
    """``(keys, at)``: each distinct object key among the rows that search, and the first such
    row of each (its search's point is the one kept)."""
    keys, at, seen = [], [], set()
    for i, (r, s) in enumerate(zip(rows, searching)):
        if s and r not in seen:
            seen.add(r)
            keys.append(r)
            at.append(i)
    return keys, at


def _keep_contacts(keys, x):
    if len(_CONTACTS) > 200_000:
        _CONTACTS.clear()
    _CONTACTS.update(zip(keys, np.asarray(x, np.float64)))


def _presses(plat: Platform, objs, key, shared, *, chunk, batch, contacts_for=None, **job_kw):
    """``program.run`` of ``make_jobs(objs, key, **job_kw)`` from each object's contact point.

    On a physics platform's slot pool, an object whose contact point is not known yet
    searches it in the slot of its press, first (:data:`sims.search.SEARCH_FIRST`), and the
    contact searches of ``contacts_for`` (objects not known yet) run as more jobs of the same
    call; every point found is kept (:func:`contact_points`).  Elsewhere: the contact points
    first (:func:`contact_points`), then the presses.
    """
    physics = plat.physics
    if not (physics and plat.schedule == "pool"):
        if physics and contacts_for is not None:
            contact_points(plat, contacts_for, chunk=chunk, batch=batch)
        jobs = program.make_jobs(objs, key, **job_kw, **_contact_jobs(plat, objs, chunk, batch))
        return program.run(plat, jobs, shared, chunk=chunk, batch=batch)
    rows, _, _ = _missing_contacts(plat, objs)
    n = len(rows)
    search_first = np.array([r not in _CONTACTS for r in rows], bool)
    theta0 = np.array([_CONTACTS.get(r, 0.0) for r in rows], np.float64)
    jobs = program.make_jobs(objs, key, theta0=theta0, **job_kw)
    cs = contact_search(plat, n)
    spec = _spec(plat, cs, offset=float(plat.contact_force), n=n)
    spec = spec._replace(
        reaches=np.where(search_first, spec.reaches, 0).astype(np.int32),
        order=np.where(search_first, SEARCH_FIRST, ALONE).astype(np.int32),
    )
    keys, at = _first_rows(rows, search_first)  # the point each object's first row finds
    if contacts_for is not None:  # the other objects' contact searches, as jobs of this call
        more_rows, more, more_idx = _missing_contacts(plat, contacts_for)
        pressed = set(rows)
        sel = [i for r, i in zip(more, more_idx) if r not in pressed]
        if sel:
            sub = jax.tree_util.tree_map(lambda a: np.asarray(a)[np.asarray(sel)], contacts_for)
            m = len(sel)
            cm = _spec(plat, contact_search(plat, m), offset=float(plat.contact_force), n=m)
            reach = _reach_jobs(sub, cm, np.zeros(m))
            jobs = jax.tree_util.tree_map(lambda a, b: np.concatenate([a, b]), jobs, reach)
            spec = jax.tree_util.tree_map(lambda a, b: np.concatenate([a, b]), spec, cm)
            keys += [more_rows[i] for i in sel]
            at += list(range(n, n + m))
    if not keys:  # every contact point known
        return program.run(plat, jobs, shared, chunk=chunk, batch=batch)
    res, found = program.run_search(plat, jobs, spec, shared, chunk=chunk, batch=batch)
    at = np.asarray(at)
    ok = np.asarray(found.ok, bool)[at]
    _keep_contacts(keys, np.where(ok, np.asarray(found.dtheta, np.float64)[at], np.nan))
    return jax.tree_util.tree_map(lambda a: np.asarray(a)[:n], res)


def _c_presses(plat: Platform, objs, key, shared, *, nthread=0, **job_kw):
    """:func:`_presses` on MuJoCo C (:func:`sims.cpress.c_presses`: the contact points by
    the same search on C, kept by that call alone, then the jobs from them)."""
    from . import cpress

    engine = cpress.Engine(plat, int(np.shape(objs.family)[0]), nthread=nthread)
    return cpress.c_presses(engine, objs, key, shared, **job_kw)


def _spec(plat: Platform, search: dict, *, offset: float, n: int, order=ALONE) -> SearchSpec:
    """The :class:`SearchSpec` of ``n`` settled searches with :func:`sims.settled.settled_truth`'s
    arguments ``search`` (``target``, ``guess``, ``reaches``, ``rtol``, ``bisect_every``,
    ``xtol``; ``guess`` as the first reach, :func:`sims.search.first_from`)."""
    f32 = lambda v: np.full(n, v, np.float32)  # noqa: E731
    guess = np.broadcast_to(np.asarray(search.get("guess", np.nan), np.float64), (n,))
    return SearchSpec(
        target=np.asarray(search["target"], np.float32),
        offset=f32(offset),
        first=first_from(guess, plat.stroke, np),
        rtol=f32(search.get("rtol", TRUTH_RTOL)),
        xtol=f32(search.get("xtol", 0.0)),
        reaches=np.full(n, int(search["reaches"]), np.int32),
        bisect_every=np.full(n, int(search.get("bisect_every", 0)), np.int32),
        order=np.full(n, order, np.int32),
    )


def _reach_jobs(objs, spec: SearchSpec, theta0):
    """The reach jobs of searches ``spec`` (each to its search's first reach) from ``theta0``."""
    return program.make_jobs(
        objs, jax.random.PRNGKey(0), mode=program.REACH, target=spec.first, theta0=theta0
    )


def _contact_jobs(plat: Platform, objs, chunk, batch) -> dict:
    """``make_jobs`` keywords of a physics object's contact point (none for law objects)."""
    if not plat.physics:
        return {}
    return {"theta0": contact_points(plat, objs, chunk=chunk, batch=batch)}


# ---------------------------------------------------------------- API
def learning_curves(
    plat: Platform,
    objs: Objects,
    max_force: float = 10.0,
    points: int = 32,
    *,
    sensor: SensorModel = DEFAULT_SENSOR,
    key=None,
    on_unreachable: str = "nan",
    sensing: str = "moving",
    chunk: int | None = None,
    batch: int | None = None,
    contacts_for=None,
    engine: str = "mjx",
    nthread: int = 0,
):
    """Learning phase (Fig. 2): press each object from first contact up to ``max_force``.

    One continuous press per object; the curve's points are the Δθ at which
    the running maximum of the sensor reading crosses ``points`` equally
    spaced ΔF levels ``max_force · k / points`` (k = 1..points), the rows
    the topographic map is built on.

    Args:
      plat: platform from :func:`sims.load`.
      objs: ``[n]`` objects.
      max_force: top ΔF of the press [N].
      points: points per curve (2..64).
      sensor: the tactile sensor model.
      key: ``jax.random`` key for the sensor noise, or one key per object
        (:func:`sims.program.object_keys`).
      on_unreachable: ``"nan"`` (default: NaN rows, and a warning that counts
        them, for objects the platform cannot press to ``max_force``) or
        ``"raise"``.
      sensing: ``"moving"`` (the readings of a constant-speed press) or
        ``"held"`` (physics objects: every point read settled, stop by stop;
        see :func:`sims.press._step_physics`).
      chunk, batch: objects per vmap chunk and per compiled call
        (:func:`sims.program.run`; results do not depend on them).
      contacts_for: physics objects: more objects whose contact points
        (:func:`contact_points`) the call also finds, so that their searches
        share the presses' slots (a sweep's acquisitions, while its few
        training presses run); their later presses find them known.
      engine: ``"mjx"`` (default: the platform's press program) or ``"c"`` (physics
        objects: the same jobs on MuJoCo C, :mod:`sims.cpress`, float64, on ``nthread``
        CPU threads, 0: every CPU; each reading drawn from the object's key as MJX
        draws it, so the curves differ from MJX's by the physics' precision alone).
        A few long held presses (a map's training objects) are latency-bound: MuJoCo C
        steps a pin bed in ~40 µs where a GPU step costs ~0.5 ms at any width.
        ``chunk``, ``batch`` and ``contacts_for`` are MJX's (``contacts_for`` is refused).

    Returns:
      ``(curves_dF, curves_dtheta)``, NumPy ``[n, points]`` arrays ready for
      :func:`stiffjax.learn_map` / :class:`stiffjax.Stream`.
    """
    _check_platform(plat)
    n = _check_objects_for(plat, objs)
    check_sensor(sensor)
    _check_choice("on_unreachable", on_unreachable, ("raise", "nan"))
    code = _sensing(plat, sensing)
    if not isinstance(points, (int, np.integer)) or not 2 <= points <= program.N_LEVELS:
        fail(f"points must be an integer in [2, {program.N_LEVELS}], got {points!r}.")
    _check_force_top(plat, max_force, sensor, "max_force")
    _check_stiffness(plat, objs, max_force)
    _check_choice("engine", engine, ENGINES)
    if engine == "c" and not plat.physics:
        fail("engine='c' presses physics objects: load the platform with objects='physics'.")
    if engine == "c" and contacts_for is not None:
        fail("contacts_for shares MJX's slots: it has no meaning with engine='c'.")
    levels = float(max_force) * np.arange(1, points + 1, dtype=np.float32) / points
    if contacts_for is not None:
        _check_objects_for(plat, contacts_for)
    shared = program.make_shared(None, sensor, plat.contact_force)
    job_kw = dict(levels=levels, f_safe=safe_force(plat, max_force, sensor), sensing=code)
    if engine == "c":
        res = _c_presses(plat, objs, _key(key), shared, nthread=nthread, **job_kw)
    else:
        res = _presses(
            plat, objs, _key(key), shared, chunk=chunk, batch=batch, contacts_for=contacts_for,
            **job_kw,
        )  # fmt: skip
    bad = _unreachable(res, f"learning press to {max_force:g} N", on_unreachable)
    dth = np.array(res.levels_dtheta[:, :points], np.float64)
    dth = _strictly_increasing(dth)
    dth[bad] = np.nan
    dF = np.broadcast_to(levels, (n, points)).astype(np.float32).copy()
    dF[bad] = np.nan
    return dF, dth.astype(np.float32)


def acquire_samples(
    plat: Platform,
    objs: Objects,
    mode: str = "position",
    n: int = 3,
    *,
    policy: PositionPolicy | None = None,
    levels=None,
    max_force: float = 10.0,
    sensor: SensorModel = DEFAULT_SENSOR,
    key=None,
    on_unreachable: str = "nan",
    sensing: str = "moving",
    chunk: int | None = None,
    batch: int | None = None,
):
    """Initial samples of the actuation phase (Section 3.1, Fig. 3).

    * ``mode="position"``: the joint moves by increments chosen online with
      the Eq. 1 rule (:func:`stiffjax.next_step`) from the measured slope
      R = ΔF/Δθ (Eq. 2) of the last sample; the first increment is
      ``policy.first_step``.  Each sample is (reading at the commanded Δθ,
      commanded Δθ).
    * ``mode="force"``: the press stops at fixed ΔF levels and records the
      Δθ where the reading first reaches each (default
      ``stiffjax.force_levels(max_force, n)``).

    Args:
      plat, objs: platform and ``[n_obj]`` objects.
      mode: ``"position"`` or ``"force"``.
      n: number of samples (position: 2..8).
      policy: the fitted :class:`stiffjax.PositionPolicy` (position mode).
      levels: ``[n]`` increasing ΔF levels [N] (force mode).
      max_force: the force range [N]: default force levels are taken from it,
        and objects must be integrable up to it (position mode stops, flagged,
        only at the sensor's or actuators' limit).
      sensor, key, on_unreachable, sensing, chunk, batch: as in :func:`learning_curves`
        (``"held"``: each position sample is the settled reading at its
        commanded Δθ; each force sample the Δθ where the settled readings
        reach its level).

    Returns:
      ``(samples_dF, samples_dtheta)`` NumPy ``[n_obj, n]``.
    """
    _check_platform(plat)
    _check_objects_for(plat, objs)
    check_sensor(sensor)
    _check_choice("mode", mode, ("position", "force"))
    _check_choice("on_unreachable", on_unreachable, ("raise", "nan"))
    code = _sensing(plat, sensing)
    contact = _contact_jobs(plat, objs, chunk, batch)
    if mode == "position":
        if not isinstance(policy, PositionPolicy):
            fail(
                "position-mode sampling needs policy=stiffjax.fit_position_policy(curves_dF, "
                "curves_dtheta, n) "
                f"(a PositionPolicy), got {type(policy).__name__}."
            )
        if not isinstance(n, (int, np.integer)) or not 2 <= n <= program.N_POS:
            fail(f"position-mode n must be an integer in [2, {program.N_POS}], got {n!r}.")
        top = min(sensor.saturation, plat.force_limit) - plat.contact_force
        _check_stiffness(plat, objs, max_force)  # the range the samples are meant to span
        jobs = program.make_jobs(
            objs,
            _key(key),
            n_pos=int(n),
            f_safe=top + plat.contact_force,
            sensing=code,
            **contact,
        )
        res = program.run(
            plat,
            jobs,
            program.make_shared(policy, sensor, plat.contact_force),
            chunk=chunk,
            batch=batch,
        )
        bad = _unreachable(res, "position-control sampling", on_unreachable)
        dF, dth = np.array(res.pos_dF[:, :n]), np.array(res.pos_dtheta[:, :n])
    else:
        if levels is None:
            if not isinstance(n, (int, np.integer)) or not 1 <= n <= program.N_LEVELS:
                fail(f"force-mode n must be an integer in [1, {program.N_LEVELS}], got {n!r}.")
            levels = np.asarray(force_levels(max_force, int(n)))
        levels = np.asarray(levels, np.float32)
        if levels.ndim != 1 or levels.size < 1 or levels.size > program.N_LEVELS:
            fail(
                f"levels must be a 1-D array of 1..{program.N_LEVELS} ΔF values, got shape "
                f"{levels.shape}."
            )
        if not np.all(np.isfinite(levels)) or np.any(levels <= 0) or np.any(np.diff(levels) <= 0):
            fail(f"levels must be finite, > 0 and strictly increasing, got {levels.tolist()}.")
        _check_force_top(plat, levels[-1], sensor, "the top force level")
        _check_stiffness(plat, objs, levels[-1])
        jobs = program.make_jobs(
            objs,
            _key(key),
            levels=levels,
            f_safe=safe_force(plat, levels[-1], sensor),
            sensing=code,
            stop_dF=sample_stop_dF(levels),
            **contact,
        )
        res = program.run(
            plat,
            jobs,
            program.make_shared(None, sensor, plat.contact_force),
            chunk=chunk,
            batch=batch,
        )
        bad = _unreachable(res, f"force-control sampling up to {levels[-1]:g} N", on_unreachable)
        dth = np.array(res.levels_dtheta[:, : levels.size])
        dF = np.broadcast_to(levels, dth.shape).copy()
    dF[bad], dth[bad] = np.nan, np.nan
    return dF.astype(np.float32), dth.astype(np.float32)


def ground_truth(
    plat: Platform,
    objs: Objects,
    target_force,
    *,
    sensor: SensorModel = DEFAULT_SENSOR,
    refine: int | None = None,
    chunk: int | None = None,
    batch: int | None = None,
):
    """The Δθ that actually produces the target force on each object.

    Found in simulation by a dense press (every step is a point; Δθ is
    interpolated where the *true* contact force crosses ΔF_T), then
    optionally refined by ``refine`` secant steps, each a settled
    :func:`reach`.

    Args:
      plat, objs: platform and ``[n]`` objects.
      target_force: ΔF_T [N], scalar or ``[n]``.
      sensor: the robot's sensor: ΔF_T + F_0 above its saturation is refused
        (the truth itself uses the true force).
      refine: secant refinements through settled reaches (law objects:
        default 1, 0 = press only; physics objects: at most this many
        reaches, default :data:`sims.settled.TRUTH_REACHES`, stopping once the settled
        force is within :data:`sims.settled.TRUTH_RTOL` of ΔF_T).
      chunk, batch: as in :func:`learning_curves`.

    Returns:
      ``(dtheta [n], reachable [n] bool)``; unreachable objects (too soft for
      the stroke, or the actuators' force limit; physics objects: also a
      search that did not converge) get NaN and False.
    """
    _check_platform(plat)
    n = _check_objects_for(plat, objs)
    check_sensor(sensor)
    target = _per_object(target_force, n, "target_force")
    if not np.all(np.isfinite(target)) or np.any(target <= 0):
        fail("target_force must be finite and > 0 (a force increment above first contact).")
    _check_force_top(plat, target.max(), sensor, "target_force")
    _check_stiffness(plat, objs, target)
    lo = 0.97 * target  # a second level just below gives the local slope for refinement
    truth = np.stack([target, lo], axis=1)
    contact = _contact_jobs(plat, objs, chunk, batch)
    jobs = program.make_jobs(
        objs,
        jax.random.PRNGKey(0),
        truth=truth,
        f_safe=np.minimum(1.2 * target + 0.5 + plat.contact_force, plat.force_limit),
        **contact,
    )
    res = program.run(
        plat, jobs, program.make_shared(None, IDEAL, plat.contact_force), chunk=chunk, batch=batch
    )
    ok = np.asarray(res.status) == 0
    dth = np.array(res.truth_dtheta[:, 0], np.float64)
    if plat.physics:
        reaches = TRUTH_REACHES if refine is None else int(refine)
        dth, ok = _truth(plat, objs, target, dth, ok, reaches, chunk, batch)
        return dth.astype(np.float32), ok
    slope = (target - lo) / np.maximum(dth - np.asarray(res.truth_dtheta[:, 1]), 1e-9)
    for _ in range(1 if refine is None else int(refine)):
        f, st = _reach(plat, objs, np.where(ok, dth, 0.0), chunk, batch)
        ok &= st == 0
        dth = dth + (target - f) / slope
    dth[~ok] = np.nan
    return dth.astype(np.float32), ok


def reach(
    plat: Platform,
    objs: Objects,
    dtheta,
    *,
    return_status: bool = False,
    chunk: int | None = None,
    batch: int | None = None,
):
    """The force actually reached when the joint is driven to Δθ past first contact.

    The servo approaches at the object's press speed (as its presses, so the
    same θ_0), brakes onto θ_0 + Δθ and the program waits until position and
    force have settled (settle detection), then reports the true contact
    force averaged over the settled steps.  A target that needs more force
    than the actuators give stalls short of it and comes back NaN (status
    ``NOT_SETTLED``) after ``plat.stall_steps``.

    Args:
      plat, objs: platform and ``[n]`` objects.
      dtheta: Δθ targets (platform units), scalar or ``[n]``; NaN entries
        are skipped (NaN out).
      return_status: also return the ``[n]`` status bits.
      chunk, batch: as in :func:`learning_curves`.

    Returns:
      ΔF reached ``[n]`` [N] (NaN where the target could not be held or
      settled), and the statuses if asked.
    """
    _check_platform(plat)
    n = _check_objects_for(plat, objs)
    dtheta = _per_object(dtheta, n, "dtheta")
    given = np.isfinite(dtheta)
    if np.any(dtheta[given] < 0) or np.any(dtheta[given] > plat.stroke):
        fail(
            f"dtheta must be in [0, {plat.stroke:g}] {plat.unit} (the {plat.name}'s stroke past "
            "first "
            f"contact), got values in [{np.nanmin(dtheta):g}, {np.nanmax(dtheta):g}]."
        )
    f, status = _reach(plat, objs, np.where(given, dtheta, 0.0), chunk, batch)
    f = np.where(given & (status == 0), f, np.nan).astype(np.float32)
    return (f, status) if return_status else f


def acquire(
    plat: Platform,
    objs: Objects,
    *,
    max_force: float = 10.0,
    points: int = 32,
    policy: PositionPolicy | None = None,
    n: int = 3,
    levels=None,
    target_force=5.0,
    sensor: SensorModel = DEFAULT_SENSOR,
    key=None,
    sensing: str = "moving",
    chunk: int | None = None,
    max_steps: int | None = None,
    batch: int | None = None,
    chain: bool | None = None,
) -> Acquisition:
    """Everything a sweep needs from each object, in one press per object.

    The learning curve (as :func:`learning_curves`), the initial samples
    (position mode with ``policy``, else force mode at ``levels``, default
    ``force_levels(max_force, n)``) and the ground truth at ``target_force``
    (true force, as :func:`ground_truth`) all come from the same press, so
    an object costs one press of a few hundred steps at most (``sensing``:
    as in :func:`learning_curves`; the truth is settled either way).
    ``chunk``, ``batch`` and ``max_steps`` are passed to :func:`sims.program.run`.
    ``chain`` (physics objects on the pool schedule): each press's settled truth searched in
    the press's slot as soon as it is over (:data:`sims.search.JOB_FIRST`) rather than in a
    second call; default: where the pool narrows (``plat.narrow``, a GPU's), whose queue
    tails it removes (a one-width CPU pool has no such tail: there the chained call was no
    faster, benchmarks/PHYSICS.md §2).  Chained, an object whose contact point is not known
    yet searches it in the same slot first (:data:`sims.search.CONTACT_JOB_TRUTH`: the
    contact search, the press, its settled truth) instead of in a call of its own before
    (not with ``max_steps``, which would cap the contact search too).  Results are the same
    either way.

    Returns:
      :class:`Acquisition` (NumPy arrays, NaN where an object did not finish).
    """
    _check_platform(plat)
    n_obj = _check_objects_for(plat, objs)
    check_sensor(sensor)
    code = _sensing(plat, sensing)
    if not isinstance(points, (int, np.integer)) or not 2 <= points <= program.N_LEVELS:
        fail(f"points must be an integer in [2, {program.N_LEVELS}], got {points!r}.")
    target = _per_object(target_force, n_obj, "target_force")
    _check_force_top(plat, max(max_force, float(target.max())), sensor, "max_force")
    _check_stiffness(plat, objs, max(max_force, float(target.max())))
    curve = float(max_force) * np.arange(1, points + 1, dtype=np.float32) / points
    if policy is None:
        lv = np.asarray(force_levels(max_force, n) if levels is None else levels, np.float32)
        n_pos, shared = 0, program.make_shared(None, sensor, plat.contact_force)
    else:
        if not isinstance(policy, PositionPolicy):
            fail(f"policy must be a stiffjax.PositionPolicy, got {type(policy).__name__}.")
        lv, n_pos, shared = (
            np.zeros(0, np.float32),
            int(n),
            program.make_shared(policy, sensor, plat.contact_force),
        )
    if points + lv.size > program.N_LEVELS:
        fail(f"points + force levels must be <= {program.N_LEVELS}, got {points} + {lv.size}.")
    f_safe = safe_force(plat, max(max_force, float(target.max())), sensor)
    if (
        policy is not None
    ):  # Eq. 1 may place a sample above the curve's top: allow the sensor's range
        f_safe = max(f_safe, min(sensor.saturation, plat.force_limit))
    if chain is None:
        chain = bool(plat.narrow)
    chained = bool(chain) and plat.physics and plat.schedule == "pool"
    # an unknown contact point is searched in the press's slot, first; not under a step cap
    # of the caller's (max_steps), which the slot's contact search would run under too
    in_slot = chained and max_steps is None
    if in_slot:
        rows, _, _ = _missing_contacts(plat, objs)
        unknown = np.array([r not in _CONTACTS for r in rows], bool)
        contact = {"theta0": np.array([_CONTACTS.get(r, 0.0) for r in rows], np.float64)}
    else:
        contact = _contact_jobs(plat, objs, chunk, batch)
    jobs = program.make_jobs(
        objs,
        _key(key),
        levels=np.concatenate([curve, lv]),
        truth=target[:, None],
        n_pos=n_pos,
        f_safe=f_safe,
        sensing=code,
        stop_dF=float(max_force) / points,
        **contact,
    )
    if chained:  # the press, then its settled truth in the same slot (sims.search.JOB_FIRST)
        truth_spec = _spec(
            plat,
            dict(target=target, reaches=TRUTH_REACHES, rtol=TRUTH_RTOL),
            offset=0.0,
            n=n_obj,
            order=JOB_FIRST,
        )
        # an unknown contact point: its search first (CONTACT_JOB_TRUTH), the truth's rule
        # then the pool's (sims.search: TRUTH_RTOL, TRUTH_REACHES, as above)
        spec = truth_spec
        if in_slot:
            cs = _spec(plat, contact_search(plat, n_obj), offset=float(plat.contact_force), n=n_obj)
            cs = cs._replace(order=np.full(n_obj, CONTACT_JOB_TRUTH, np.int32))
            spec = jax.tree_util.tree_map(
                lambda c, t: np.where(unknown, c, t).astype(np.asarray(t).dtype), cs, truth_spec
            )
        res, found = program.run_search(
            plat, jobs, spec, shared, chunk=chunk, max_steps=max_steps, batch=batch
        )
        if in_slot and unknown.any():  # the contact points found (NaN: none), kept
            keys, at = _first_rows(rows, unknown)
            th0 = np.asarray(res.theta0, np.float64)[at]
            no_contact = (np.asarray(res.status)[at] & program.NO_CONTACT) != 0
            _keep_contacts(keys, np.where(no_contact, np.nan, th0))
    else:
        res = program.run(plat, jobs, shared, chunk=chunk, max_steps=max_steps, batch=batch)
    status = np.asarray(res.status)
    ok = status == 0
    lev = np.array(res.levels_dtheta, np.float64)
    cdt = _strictly_increasing(lev[:, :points])
    cdF = np.broadcast_to(curve, cdt.shape).copy()
    if policy is None:
        sdt = lev[:, points : points + lv.size]
        sdF = np.broadcast_to(lv, sdt.shape).copy()
    else:
        sdF, sdt = (
            np.array(res.pos_dF[:, :n_pos], np.float64),
            np.array(res.pos_dtheta[:, :n_pos], np.float64),
        )
    truth = np.array(res.truth_dtheta[:, 0], np.float64)
    if chained:  # the search started from the press's crossing, once the press was over
        truth = np.where(found.ok, np.asarray(found.dtheta, np.float64), np.nan)
        found = ok & np.asarray(found.ok, bool)
    elif plat.physics:  # the press's crossing starts the search on settled reaches
        truth, found = _truth(plat, objs, target, truth, ok, TRUTH_REACHES, chunk, batch)
    if plat.physics:
        status = np.where(ok & ~found, program.NOT_SETTLED, status)
        ok = ok & found
    for a in (cdF, cdt, sdF, sdt):
        a[~ok] = np.nan
    truth[~ok] = np.nan
    f32 = lambda a: a.astype(np.float32)  # noqa: E731
    return Acquisition(
        f32(cdF), f32(cdt), f32(sdF), f32(sdt), f32(truth), ok, status, np.asarray(res.steps)
    )


def to_stream(acq: Acquisition, target_dF) -> Stream:
    """A :class:`stiffjax.Stream` from an :class:`Acquisition` (ΔF_T per object or scalar)."""
    n = acq.curves_dF.shape[0]
    return Stream(
        samples_dF=jnp.asarray(acq.samples_dF),
        samples_dtheta=jnp.asarray(acq.samples_dtheta),
        curves_dF=jnp.asarray(acq.curves_dF),
        curves_dtheta=jnp.asarray(acq.curves_dtheta),
        target_dF=jnp.broadcast_to(jnp.asarray(target_dF, jnp.float32), (n,)),
    )


# ---------------------------------------------------------------- helpers
def _reach_fn(plat, chunk, batch):
    """The settled MJX reach :func:`sims.settled.settled_truth` searches with."""
    return lambda o, x: _reach(plat, o, x, chunk, batch)


def _truth(plat, objs, target, guess, ok, reaches, chunk, batch):
    """The settled truth search (:func:`sims.settled.settled_truth`'s): in the slots on the
    pool schedule (:func:`_search`), else in host rounds of reaches."""
    if plat.schedule != "pool":
        return settled_truth(
            plat, objs, target, guess, ok, reaches, reach_fn=_reach_fn(plat, chunk, batch)
        )
    theta0 = contact_points(plat, objs, chunk=chunk, batch=batch)
    return _search(
        plat, objs, target, guess, ok, reaches, theta0=theta0, offset=0.0, rtol=TRUTH_RTOL,
        chunk=chunk, batch=batch,
    )  # fmt: skip


def _search(
    plat, objs, target, guess, ok, reaches, *, theta0, offset, rtol, bisect_every=0, xtol=0.0,
    chunk=None, batch=None,
):  # fmt: skip
    """:func:`sims.settled.settled_truth`'s search run in the press program's slots
    (:func:`sims.program.run_search`): the same arguments (``offset`` added to each reach's
    ΔF, ``theta0`` the reaches' zero) and results, ``(dtheta [n] float64, converged [n])``."""
    target = np.asarray(target, np.float64)
    n = target.shape[0]
    ok = np.asarray(ok, bool)
    out, conv = np.full(n, np.nan), np.zeros(n, bool)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return out, conv
    k = idx.size
    spec = _spec(
        plat,
        dict(
            target=target[idx], guess=np.asarray(guess, np.float64)[idx], reaches=reaches,
            rtol=rtol, xtol=xtol, bisect_every=bisect_every,
        ),
        offset=offset,
        n=k,
    )  # fmt: skip
    sub = jax.tree_util.tree_map(lambda a: np.asarray(a)[idx], objs)
    jobs = _reach_jobs(sub, spec, np.asarray(theta0)[idx])
    _, found = program.run_search(
        plat, jobs, spec, program.make_shared(None, IDEAL, plat.contact_force), chunk=chunk,
        batch=batch,
    )  # fmt: skip
    conv[idx] = np.asarray(found.ok, bool)
    out[idx] = np.where(conv[idx], np.asarray(found.dtheta, np.float64), np.nan)
    return out, conv


def _reach(plat, objs, dtheta, chunk, batch=None, theta0=None):
    """Settled true ΔF and statuses of reaches to ``dtheta`` past each object's contact
    point (physics: ``theta0``, default :func:`contact_points`)."""
    if plat.physics and theta0 is None:
        theta0 = contact_points(plat, objs, chunk=chunk, batch=batch)
    jobs = program.make_jobs(
        objs,
        jax.random.PRNGKey(0),
        mode=program.REACH,
        target=np.asarray(dtheta, np.float32),
        theta0=theta0,
    )
    res = program.run(
        plat, jobs, program.make_shared(None, IDEAL, plat.contact_force), chunk=chunk, batch=batch
    )
    return np.asarray(res.force_end, np.float64), np.asarray(res.status)


def sample_stop_dF(levels) -> float:
    """A held sampling press's ΔF between settled stops [N]: at most the smallest gap of the
    force ``levels`` (from 0) and a 32nd of the top level, so every level is read near a stop."""
    levels = np.asarray(levels)
    return min(float(np.diff(levels, prepend=0.0).min()), float(levels[-1]) / 32)


def safe_force(plat, top, sensor):
    """Force at which a press gives up: a margin above the top level, within limits."""
    return float(
        min(
            1.2 * float(top) + 0.5 + plat.contact_force,
            plat.force_limit,
            max(sensor.saturation, float(top) + plat.contact_force + 1e-3),
        )
    )


def _per_object(x, n, name):
    x = np.asarray(x, np.float64)
    if x.ndim == 0:
        return np.full(n, float(x))
    if x.shape != (n,):
        fail(f"{name} must be a scalar or one value per object, shape ({n},), got shape {x.shape}.")
    return x.copy()


def _strictly_increasing(dth):
    """Crossings of one press are non-decreasing; break exact ties (two levels
    crossed at one stalled step) by 1e-6 units so the curve is a press."""
    out = np.maximum.accumulate(np.where(np.isnan(dth), -np.inf, dth), axis=1)
    steps = np.arange(dth.shape[1]) * 1e-6
    out = np.maximum.accumulate(out - steps, axis=1) + steps
    return np.where(np.isnan(dth), np.nan, out)
