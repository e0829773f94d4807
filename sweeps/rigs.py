"""The rigs a sweep presses its objects on: the MJX-free analytic laws, or an MJX robot.

A :class:`Rig` wraps one platform (``--platform analytic|gripper|finger``;
the MJX ones are :class:`sims.Platform`) behind the same five questions about
a batch of objects, so the sweep code is the same for all: learning curves,
initial samples (force or position control), ground truth Δθ at a target
force, and the force reached when the joint is driven to an estimated Δθ.
"""

from __future__ import annotations

import dataclasses
import re
import sys
import threading
import warnings
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import stiffjax as sj
from stiffjax import laws

from .common import SWEEP_PLATFORMS

# The library is un-jitted (callers compose); a sweep calls these once per
# chunk with concrete arrays, where eager op-by-op dispatch would cost more
# than the work, so it jits them here.
_sample_objects = jax.jit(laws.sample_objects, static_argnames=("n", "families", "delta_range"))
_learning_curves = jax.jit(laws.learning_curves, static_argnames=("points",))
_force_samples = jax.jit(laws.force_samples)
_position_samples = jax.jit(laws.position_samples, static_argnames=("n",))
_force = jax.jit(laws.force)
learn_map = jax.jit(sj.learn_map, static_argnames=("rows", "capacity"))
fit_position_policy = jax.jit(sj.fit_position_policy, static_argnames=("n", "span", "degree"))
stream_columns = jax.jit(sj.stream_columns)


@dataclass
class Rig:
    """A sweep's view of a platform (``sim``: the :class:`sims.Platform` of an MJX one).

    ``batch`` (MJX only): objects per compiled call of the press program
    (:func:`sims.program.run`).  A sweep sets it once (:meth:`one_program`)
    so the training press, every acquisition chunk and every reach run the
    same program shape: one compile (~10 s each on a GPU) and one persistent
    cache entry instead of one per batch size.  ``None``: one call per
    request, each size compiling its own program.
    """

    name: str
    units: str  # displacement units of Δθ
    sim: Any = None  # the sims platform for MJX ones
    batch: int | None = None
    sensing: str = "moving"  # physics objects: "moving" or "held" readings (sims.acquire)

    def one_program(self) -> Rig:
        """This platform running every MJX request as calls of one fixed shape.

        Physics platforms: ``sims`` ``batch`` jobs a call on the pool's ``chunk`` slots
        (a padding job costs nothing there).  Law objects: the shape is the MJX platform's
        own vmap chunk (``sims`` ``chunk``:
        128 objects on CPU, 16384 on an accelerator), the most objects any of
        its calls ever vmapped, so memory stays what it was.  A small request
        (8 training objects, a small acquisition chunk) is padded up to it,
        which costs far less than a compile: on an H100 a step takes 0.53 ms
        for 4096 objects and 1.8 ms for 65536, and on a CPU the padding is
        at most 127 objects.  A large request (the reaches, several per
        object) runs as several calls.
        """
        if self.sim is None:
            return self
        return dataclasses.replace(self, batch=int(self.sim.batch or self.sim.chunk))

    def start_compile(self):
        """Trace the MJX press program (the fixed-shape one of
        :meth:`one_program`) and start compiling it in the background; the
        first press waits for it.  A no-op on the analytic platform or without a fixed ``batch``.
        See :func:`sims.program.precompile`."""
        if self.sim is None or not self.batch:
            return None
        from sims import program

        return program.precompile(self.sim, self.batch)

    # -- objects ---------------------------------------------------------
    def make_objects(self, key, n, families, delta_range=None):
        """``delta_range``: their δ_ref range [mm] (default :func:`laws.sample_objects`'s)."""
        kw = {} if delta_range is None else {"delta_range": tuple(delta_range)}
        if self.sim is None:
            return _sample_objects(key, n, tuple(families), **kw)
        import sims

        if self.physics:  # pin beds on the platform's own bed
            kw["grid"] = self.sim.grid
        # Eager, op by op, as the MJX sweeps always drew them: the jitted
        # draw fuses the ops and differs from it in the last bit of p1, p2.
        return sims.make_objects(key, n, families=families, **kw)

    def training_objects(self, n, families, **ranges):
        """The deterministic learning set: law objects (:func:`laws.training_objects`),
        or pin beds (:func:`sims.physical.training_objects`) on a physics platform:
        no analytic law in training either."""
        if self.physics:
            from sims import physical

            return physical.training_objects(n, families, grid=self.sim.grid, **ranges)
        return laws.training_objects(n, families, **ranges)

    @property
    def physics(self) -> bool:
        """Whether the objects are physics pin beds (an MJX platform loaded for them)."""
        return self.sim is not None and self.sim.physics

    # -- physics ---------------------------------------------------------
    def contact_points(self, objs):
        """Physics objects: their contact points (:func:`sims.acquire.contact_points`, kept
        for every later press of the same objects on this platform)."""
        import importlib

        acquisition = importlib.import_module("sims.acquire")
        return acquisition.contact_points(self.sim, objs, batch=self.batch)

    # on_unreachable (MJX only, see sims.learning_curves): "raise", or "nan" (sims' default)
    # rows for objects the platform cannot press through.
    def learning_curves(
        self, objs, max_force, points, sensor, key, on_unreachable="raise", contacts_for=None
    ):
        """``contacts_for`` (physics): more objects whose contact points the same call finds
        (:func:`sims.learning_curves`)."""
        if self.sim is None:
            return _learning_curves(objs, max_force, points, sensor=sensor, key=key)
        import sims

        return sims.learning_curves(
            self.sim,
            objs,
            max_force=max_force,
            points=points,
            sensor=sensor,
            key=key,
            on_unreachable=on_unreachable,
            batch=self.batch,
            **({"contacts_for": contacts_for} if contacts_for is not None else {}),
            **self._sensing(),
        )

    def training_curves(
        self, objs, max_force, points, sensor, key, strict=False, contacts_for=None,
        pressing=None,
    ):  # fmt: skip
        """The learning curves of a map's training objects (``contacts_for``: as
        :meth:`learning_curves`; ``pressing``: the :class:`TrainingPresses` already pressing
        them on MuJoCo C, :func:`start_training_presses`: the contact points of
        ``contacts_for`` are searched on this platform meanwhile, then its curves collected).

        A press that cannot finish (MJX: out of stroke, force or steps) is named on stderr
        with why and left out, and the note says how many curves the map holds;
        ``strict``: it stops the study instead (``SystemExit``).  No curve left: stops.
        """
        if self.sim is None:
            return self.learning_curves(objs, max_force, points, sensor, key)
        n = int(np.shape(objs.family)[0])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            if pressing is not None:
                if contacts_for is not None:
                    self.contact_points(contacts_for)
                request = (max_force, points, sensor, key, self.sensing)
                cdF, cdt = pressing.result(self.sim, objs, request)
            else:
                more = {} if contacts_for is None else {"contacts_for": contacts_for}
                cdF, cdt = self.learning_curves(
                    objs, max_force, points, sensor, key, on_unreachable="nan", **more
                )
        cdF, cdt = np.asarray(cdF), np.asarray(cdt)
        ok = np.isfinite(cdF).all(1) & np.isfinite(cdt).all(1)
        if ok.all():
            for w in caught:  # (other warnings, as they were)
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            return cdF, cdt
        reasons = [
            re.search(r"e\.g\. (object \d+: [^(]+?) \(objects", str(w.message)) for w in caught
        ]
        why = "; ".join(m.group(1) for m in reasons if m)
        what = (
            f"{int((~ok).sum())} of {n} training object(s) could not finish the learning press "
            f"to {max_force:g} N: objects {np.flatnonzero(~ok).tolist()} ({why or 'NaN curve'})"
        )
        if strict or not ok.any():
            raise SystemExit(
                f"error: {what}. "
                + ("No training curve left: " if not ok.any() else "--strict: stopped. ")
                + "Use another training set or a lower --max-force."
            )
        print(
            f"note: {what}; left out: the map holds {int(ok.sum())} training curves "
            "(--strict stops instead)",
            file=sys.stderr,
        )
        return cdF[ok], cdt[ok]

    def _sensing(self) -> dict:
        """The ``sensing`` keyword of a sims call (physics objects only)."""
        return {"sensing": self.sensing} if self.physics else {}

    def samples(self, objs, mode, n, policy, levels, sensor, key, on_unreachable="raise"):
        if self.sim is None:
            if mode == "force":
                return _force_samples(objs, levels, sensor=sensor, key=key)
            return _position_samples(objs, policy, n, sensor=sensor, key=key)
        import sims

        return sims.acquire_samples(
            self.sim,
            objs,
            mode=mode,
            n=n,
            policy=policy,
            levels=levels,
            sensor=sensor,
            key=key,
            on_unreachable=on_unreachable,
            batch=self.batch,
            **self._sensing(),
        )

    def ground_truth(self, objs, target_dF):
        if self.sim is None:
            return laws.ground_truth(objs, target_dF)
        import sims

        out = sims.ground_truth(self.sim, objs, target_force=target_dF, batch=self.batch)
        return out[0] if isinstance(out, tuple) else out

    def acquire(self, objs, targets, *, mode, n, policy, levels, max_force, points, sensor, key):
        """Everything the sweep needs per object, U-independent: a dict of arrays.

        ``ok`` is False for an object the platform could not press through
        (MJX only); such objects never enter a stream.
        """
        if self.sim is None:
            ks, kc = jax.random.split(key)
            sdF, sdt = self.samples(objs, mode, n, policy, levels, sensor, ks)
            cdF, cdt = self.learning_curves(objs, max_force, points, sensor, kc)
            truth = self.ground_truth(objs, targets)
            ok = jnp.ones(truth.shape, bool)
        else:
            import sims

            a = sims.acquire(
                self.sim,
                objs,
                max_force=max_force,
                points=points,
                policy=policy if mode == "position" else None,
                n=n,
                levels=None if mode == "position" else levels,
                target_force=targets,
                sensor=sensor,
                key=key,
                batch=self.batch,
                **self._sensing(),
            )
            # (sims clamps a reading just below F_0 to a zero increment)
            sdF, sdt, cdF, cdt, truth, ok = (
                a.samples_dF,
                a.samples_dtheta,
                a.curves_dF,
                a.curves_dtheta,
                a.truth_dtheta,
                a.reachable,
            )
        return {
            "samples_dF": sdF,
            "samples_dtheta": sdt,
            "curves_dF": cdF,
            "curves_dtheta": cdt,
            "target_dF": targets,
            "truth": truth,
            "ok": ok,
        }

    def reach(self, objs, dtheta):
        """Force increment reached at each Δθ; ``dtheta`` may carry leading axes."""
        if self.sim is None:
            o = jax.tree_util.tree_map(
                lambda x: x.reshape((1,) * (dtheta.ndim - 1) + x.shape), objs
            )
            return _force(o, dtheta)
        import sims

        # A command past the joint's stroke saturates there (the robot cannot
        # go further).  Many U values give an object the same Δθ (known
        # objects keep one estimate, learned ones their own column): settle
        # each distinct (object, Δθ) pair once, in one batched call.
        d = np.clip(np.asarray(dtheta, np.float32), 0.0, self.sim.stroke)
        n = d.shape[-1]
        flat = d.reshape(-1, n)
        obj_idx = np.broadcast_to(np.arange(n), flat.shape).ravel()
        pairs = np.stack([obj_idx.astype(np.float64), flat.ravel().astype(np.float64)], 1)
        uniq, inverse = np.unique(pairs, axis=0, return_inverse=True)
        # Pad the pair count: to a multiple of the fixed call size when set
        # (the press program then runs as ceil(m / batch) calls of its one
        # shape), else to a power of two (one compile per bucket).  Fewer
        # distinct m also means fewer small compiles of the key split.  A
        # pool (physics) pads its calls itself and never runs the padding,
        # where these copies of the last pair would be reaches run.
        if self.sim.schedule == "pool":
            m = len(uniq)
        elif self.batch:
            m = -(-len(uniq) // self.batch) * self.batch
        else:
            m = max(64, 1 << int(np.ceil(np.log2(len(uniq)))))
        uniq = np.concatenate([uniq, np.repeat(uniq[-1:], m - len(uniq), 0)])
        sel = uniq[:, 0].astype(int)
        picked = jax.tree_util.tree_map(lambda x: np.asarray(x)[sel], objs)
        out = sims.reach(self.sim, picked, uniq[:, 1].astype(np.float32), batch=self.batch)
        out = np.asarray(out[0] if isinstance(out, tuple) else out)
        return out[inverse.ravel()].reshape(d.shape)


def _start_backend():
    try:
        jax.block_until_ready(jax.device_put(np.zeros(1, np.float32)))
    except Exception:  # noqa: BLE001 -- the first device use in the foreground raises it, once
        pass


def load_rig(name: str, families=None, sensing: str = "moving", impl: str = "jax") -> Rig:
    """A sweep's platform; ``families`` of the physics source (:data:`common.PHYSICS_FAMILIES`)
    load the MJX robot pressing pin beds (``sims.load(name, objects="physics")``);
    ``sensing`` (``--sensing``): how their presses are read (``"held"`` needs them);
    ``impl`` (``--impl``): the MJX implementation stepping them (:mod:`sims.impl`;
    ``"auto"``: :func:`resolve_impl`)."""
    if name not in SWEEP_PLATFORMS:
        raise SystemExit(
            f"error: unknown platform {name!r}; choose from {', '.join(SWEEP_PLATFORMS)}"
        )
    from .common import check_families

    source = "law" if families is None else check_families(families, name)
    if sensing not in ("moving", "held"):
        raise SystemExit(f"error: --sensing must be moving or held, got {sensing!r}")
    if sensing == "held" and source != "physics":
        raise SystemExit(
            "error: --sensing held reads settled presses of physics objects: use it with "
            "--families foam,layered,viscoelastic on --platform gripper or finger"
        )
    if impl not in ("auto", "jax", "warp"):
        raise SystemExit(f"error: --impl must be auto, jax or warp, got {impl!r}")
    if impl == "auto":
        impl = resolve_impl(source)
    if impl != "jax" and source != "physics":
        raise SystemExit(
            f"error: --impl {impl} steps physics objects: use it with --families "
            "foam,layered,viscoelastic on --platform gripper or finger"
        )
    if name == "analytic":
        return Rig("analytic", "mm")
    # JAX's backend start and first transfer (C++) overlap with importing
    # MuJoCo/MJX (Python); the first device use waits for it (backends start
    # under a lock).
    threading.Thread(target=_start_backend, name="stiffjax-backend", daemon=True).start()
    try:
        import sims
    except ImportError as e:  # pragma: no cover
        raise SystemExit(
            f"error: platform {name!r} needs MuJoCo MJX ({e}); install with pip install -e "
            "'.[sims]'"
        ) from None
    try:
        plat = sims.load(name, objects=source, **({"impl": impl} if impl != "jax" else {}))
    except ValueError as e:
        raise SystemExit(f"error: {e}") from None
    return Rig(name, getattr(plat, "unit", "joint units"), plat, sensing=sensing)


def resolve_impl(source: str) -> str:
    """``--impl auto``: ``"warp"`` for physics objects on an accelerator where NVIDIA Warp is
    installed (MuJoCo Warp's kernels: 5-10x the JAX step there, the held Fig. 6's results
    within float32 noise of JAX's, benchmarks/PHYSICS.md), else ``"jax"`` (law objects, a
    CPU, no Warp)."""
    import importlib.util

    if source != "physics" or importlib.util.find_spec("warp") is None:
        return "jax"
    return "jax" if jax.default_backend() == "cpu" else "warp"


def resolve_train_engine(engine: str, source: str, sensing: str, devices: str = "1") -> str:
    """``--train-engine auto``: ``"c"`` (:func:`start_training_presses`) for held presses of
    physics objects on one accelerator (``--devices 1``), where a map's eight training presses
    (~11,500 steps each) take ~0.5 ms a step whatever the width; else ``"mjx"`` (a sharded
    run: every process would start a worker of its own)."""
    if engine not in ("auto", "mjx", "c"):
        raise SystemExit(f"error: --train-engine must be auto, mjx or c, got {engine!r}")
    if engine == "c" and source != "physics":
        raise SystemExit(
            "error: --train-engine c presses physics objects on MuJoCo C: use it with "
            "--families foam,layered,viscoelastic on --platform gripper or finger"
        )
    if engine != "auto":
        return engine
    if source != "physics" or sensing != "held" or devices != "1":
        return "mjx"
    return "c" if jax.default_backend() != "cpu" else "mjx"


@dataclass
class TrainingPresses:
    """A map's training objects being pressed on MuJoCo C (:func:`start_training_presses`)."""

    objs: Any  # the training objects (sims.PhysicsObjects)
    request: tuple  # (max_force, points, sensor, key, sensing) they are pressed with
    pending: Any  # their sims.cworker.PendingCurves

    def result(self, plat, objs, request):
        """The curves (:meth:`sims.cworker.PendingCurves.result`), once the worker is done;
        ``objs`` and ``request`` must be those it presses with, ``plat`` a platform of its
        constants."""
        same = all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(objs, self.objs))
        same &= _request_key(request) == _request_key(self.request)
        if not same:
            self.cancel()
            raise ValueError(
                "the training objects or their press differ from those the worker presses"
            )
        return self.pending.result(plat)

    def cancel(self):
        self.pending.cancel()


def start_training_presses(
    name: str, families, n: int, max_force, points, sensor, key, sensing, grid=(5, 5)
) -> TrainingPresses:
    """Start pressing the map's ``n`` training pin beds of ``families`` on platform ``name``
    (beds of ``grid``, a sweep's platform's) on MuJoCo C in a worker process
    (:mod:`sims.cworker`): the same learning press as :meth:`Rig.learning_curves`, each
    reading drawn from its object's key as MJX draws it.  Returns at once;
    :meth:`Rig.training_curves` (``pressing=``) collects the curves."""
    from sims import cworker, physical

    objs = physical.training_objects(n, tuple(families), grid=grid)
    pending = cworker.start_learning_curves(
        name, objs, max_force, points, sensor=sensor, key=np.asarray(key), sensing=sensing,
        grid=grid,
    )  # fmt: skip
    return TrainingPresses(objs, (max_force, points, sensor, key, sensing), pending)


def _request_key(request) -> tuple:
    """A training press's (max_force, points, sensor, key, sensing), comparable."""
    max_force, points, sensor, key, sensing = request
    sensor = (float(sensor.noise_std), float(sensor.resolution), float(sensor.saturation))
    return float(max_force), int(points), sensor, np.asarray(key).tobytes(), sensing


def sensor_from(noise: float, resolution: float, saturation: float) -> sj.SensorModel:
    return sj.SensorModel(noise_std=noise, resolution=resolution, saturation=saturation)
