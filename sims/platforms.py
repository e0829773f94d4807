"""The two simulated platforms of the paper (Section 4, Fig. 10) on MuJoCo MJX.

* ``"gripper"``: a parallel two-finger gripper under position control with a
  touch sensor on each fingertip pad (Fig. 10a).  Its displacement Δθ is the
  *closing* of the gripper (the sum of both fingers' travel) in **mm**.
* ``"finger"``: a one-DoF finger on a hinge driven by two opposing pull-only
  actuators (agonist / antagonist tendons, the "artificial muscles" of
  Fig. 10b) with a fingertip touch sensor.  Its displacement Δθ is the hinge
  angle in **degrees**.

Forces are in N on both platforms, and the object laws of
:mod:`stiffjax.laws` take the object's deformation in mm, so the same sweep
defaults (ΔF up to about 10 N, Δθ of order 1-10) work on every platform and
in the analytic mode.

The object is a body on a slide joint whose restoring force follows its own
law, applied every step in JAX through ``data.qfrc_applied`` (this matches the
law at steady state independently of the body's mass; batching
``geom_solref`` instead would tie the force to mass and bend it into
solimp's sigmoid).  The gripper squeezes two such faces, each pushing back
with ``law(2 δ_face)``, so a symmetric squeeze of ``δ = δ_l + δ_r`` meets
``law(δ)`` on both pads.

Numerics: dt = 1 ms with ``implicitfast`` (2 ms is stable but its moving
presses read further from settled forces on the stiffest objects, as the
contact softness grows with solref's 2·dt time constant).  Object faces weigh
20 g: lighter ones make the contact softer, heavier ones add inertia to the
readings.  Frictionless contacts (condim 1), solref time constant 2·dt,
impedance 0.99-0.999.  float32 (the JAX default) leaves a ~0.1 % jitter on
settled forces; reaches average it.

Press speed (:func:`press_speeds`): a constant-speed press reads the law up
to errors set mostly by the *force rate* (the servo's one-step
load-compensation lag and the face's inertia), not by the speed itself, and a
vmapped chunk runs until its slowest object is done.  Each object therefore
presses at ``press_speed`` scaled by its compliance, ``δ(speed_force) /
speed_travel`` (at least 1, at most ``press_speed_max / press_speed``), so
every object softer than ``speed_travel`` [mm at 10 N] meets about the force
rate of one ``speed_travel`` soft and takes about as many steps.  What grows
with the speed is the contact transient: at first touch the force rate jumps
from 0 to k(0)·v, the servo lags one step, and θ_0 comes out later by a
fraction of a step, in proportion to the speed (it shows on the first curve
point and first position sample of near-linear soft exponential objects).
Changing speed *within* a press is no way out: the 20 g face's inertia reads
m·a (0.02 N per m/s²).

Physics objects (:mod:`sims.physical`): ``load(name, objects="physics")``
is the same robot pressing a pin bed (the scene of :mod:`sims.scene`): the
object is MuJoCo bodies, passive springs, dampers and friction contacts, its
parameters batched into the ``mjx.Model`` (:func:`sims.scene.object_model`),
and no force law is evaluated while it is pressed.  Its force channel is the
constraint force on the actuated joints (what a joint torque sensor reads:
the gripper's mean finger load; the finger's hinge torque over the 10 cm
lever), its press runs at ``press_speed`` for every object (there is no law
to scale the speed by), the scene's gravity is off (nothing in it would
feel it: :func:`sims.scene.scene_xml`), and the pad/pin contacts have
friction on an elliptic cone with their own solref / solimp
(:data:`sims.scene.SOLREF`, :data:`sims.scene.SOLIMP`).

Controllers (pure JAX, one step at a time):

* a position servo with *load compensation*: the command adds the previous
  step's constraint force on the actuated joint (what a joint torque sensor
  reads), so the servo tracks its reference as a critically damped PD whatever
  the object's stiffness and settles exactly on the target;
* the finger maps the servo torque τ to the two pull-only tensions
  ``A1 = K + max(τ, 0) / r``, ``A2 = K + max(-τ, 0) / r`` with a small
  co-contraction ``K``.  :mod:`sims.finger` exposes the raw tension input
  for the VAM / FLETE joint controller.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import io
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

from stiffjax import laws

from . import scene
from .impl import IMPLS
from .impl import make_data as impl_make_data
from .impl import put_model as impl_put_model
from .objects import fail
from .physical import check_grid
from .scene import object_model
from .types import StepOut

_HERE = os.path.dirname(os.path.abspath(__file__))

PLATFORMS = ("gripper", "finger")


def _import_mjx():
    # MuJoCo stays out of `import stiffjax`; sims imports it lazily.
    import mujoco

    if "mujoco.mjx" not in sys.modules:
        # MJX prints "Failed to import warp: ..." when the optional NVIDIA Warp
        # backend is absent; sims never uses it, so that line only alarms.
        # Anything else MJX prints on import is passed through.
        buf = io.StringIO()
        try:
            with contextlib.redirect_stdout(buf):
                import mujoco.mjx  # noqa: F401
        finally:  # what else was printed (also if the import failed) is passed through
            sys.stdout.write(
                "".join(
                    line
                    for line in buf.getvalue().splitlines(keepends=True)
                    if not line.startswith(
                        ("Failed to import warp", "Failed to import mujoco_warp")
                    )
                )
            )
    from mujoco import mjx

    return mujoco, mjx


@dataclasses.dataclass(frozen=True, eq=False)
class Platform:
    """A loaded platform: the MJX model plus the constants of its controller.

    Instances are hashable by identity, so jitted programs are cached per
    platform (one compile per platform and batch shape).

    Attributes:
      name: ``"gripper"`` or ``"finger"``.
      mj_model: the host ``mujoco.MjModel`` (for MuJoCo C baselines, viewers).
      model: the ``mjx.Model`` on the default device.
      unit: displacement unit of Δθ (``"mm"`` or ``"deg"``).
      scale: API units per model unit (1000 mm/m, 180/π deg/rad).
      dt: timestep [s].
      press_speed: press speed [API units / s] of objects at most
        ``speed_travel`` compliant (constant from the first step); softer
        objects press faster, see :func:`press_speeds`.
      press_speed_max: the fastest press [API units / s]: 2.5 ``press_speed``,
        just above what the sampled object range needs (12 mm / 5 mm); faster
        presses were not checked for accuracy.
      speed_travel: deformation [mm] at ``speed_force`` above which an object
        presses proportionally faster (:func:`press_speeds`).
      speed_force: the force [N] at which an object's compliance sets its
        press speed (the top of the default learning press).
      stroke: largest Δθ past first contact the platform can reach [API units].
      force_limit: largest force the actuators can hold [N]; targets above
        it are rejected.
      kp: servo stiffness [N/m per finger, or N·m/rad].
      contact_force: F_0, the reading that declares first contact [N].
      co_contraction: finger only, the common tension K [N].
      moment_arm: finger only, tendon moment arm [m].
      tension_max: finger only, actuator tension limit [N].
      k_stable: largest object stiffness dF/dδ [N/mm] accepted at the top of a
        press (stiffer objects are rejected): the 1 ms step stays stable well
        beyond, but the moving press drifts from settled forces as stiffness
        squared (about 1.3 % at 20 N/mm on the gripper).
      kd: joint damping of the actuated joint (read from the model).
      effort_max: gripper only, actuator force limit per finger [N].
      stop_accel: deceleration of a reach when it stops on its target
        [API units / s^2] at ``press_speed`` (gentle, so a light face never
        leaves the pad); a faster press brakes in proportion to its speed,
        so braking takes the same time (33 ms) at every speed.
      chunk: default objects per vmap chunk (``lax.map`` batch size): 128 on
        CPU (one vmap over thousands of objects thrashes the cache), 16384
        on an accelerator.
      max_steps: step budget of one program (press or reach).
      settle_steps: consecutive in-tolerance steps that declare a reach
        settled; the force reported is their mean (the position tolerance is
        met before the window starts).
      stall_steps: consecutive steps a reach may spend off target with its
        actuators at their limit before it is declared stalled (flagged
        ``NOT_SETTLED``, the outcome it had when it ran out its step budget).
    """

    name: str
    mj_model: object
    model: object
    unit: str
    scale: float
    dt: float
    press_speed: float
    press_speed_max: float
    speed_travel: float
    speed_force: float
    stroke: float
    force_limit: float
    kp: float
    contact_force: float
    co_contraction: float
    moment_arm: float
    tension_max: float
    k_stable: float
    kd: float
    effort_max: float
    stop_accel: float
    chunk: int
    max_steps: int
    settle_steps: int
    stall_steps: int
    qpos_act: tuple
    qpos_obj: tuple
    dof_act: tuple
    dof_obj: tuple
    obj_gain: float  # mm of law deformation per model unit of object joint
    objects: str = "law"  # "law" (a force law through qfrc_applied) or "physics" (a pin bed)
    grid: tuple = ()  # physics: pins per side of the bed
    layout: object = None  # physics: the bed's sims.types.Layout
    lever: float = 0.0  # finger + physics: tip lever [m] the hinge torque is read over
    rest_speed: float = 0.0  # physics: at rest below this speed [m/s] (see at_rest)
    moving_steps: int = 0  # physics: step budget of a reach or a moving press
    # how the press program runs a batch (sims.program.run): "chunks" or "pool"
    schedule: str = "chunks"
    # jobs per compiled call of a sweep's one program (sweeps.rigs.Rig.one_program; 0: chunk)
    batch: int = 0
    # physics: a press's stop not at rest this long [s] past its hold ends it (0: never)
    stop_wait: float = 0.0
    # physics: the MJX implementation the press program steps ("jax" or "warp": sims.impl)
    impl: str = "jax"
    # pool schedule: the narrower widths the slot pool moves to as its queue drains, after
    # ``chunk`` slots (sims.pool.run_pool; () : one width)
    narrow: tuple = ()

    @property
    def physics(self) -> bool:
        """Whether this platform presses physics objects (pin beds)."""
        return self.objects == "physics"

    # ------------------------------------------------------------ physics
    def displacement(self, qpos):
        """Δθ-type coordinate of the platform (API units, from the model's start pose)."""
        q = qpos[jnp.asarray(self.qpos_act)]
        if self.name == "gripper":
            return self.scale * (q[0] + q[1])  # closing, mm
        return self.scale * q[0]  # hinge angle, deg

    def object_deformation(self, qpos):
        """The object's deformation δ [mm] (gripper: both faces together; a
        pin bed: its most compressed pin)."""
        q = qpos[jnp.asarray(self.qpos_obj)]
        if self.physics:
            return 1e3 * jnp.max(q)
        return self.obj_gain * jnp.sum(q) / (2.0 if self.name == "gripper" else 1.0)

    def object_force(self, objs, qpos):
        """Generalised restoring forces on the object joints (``qfrc_applied`` entries)."""
        q = qpos[jnp.asarray(self.qpos_obj)]
        delta = self.obj_gain * q  # mm of law deformation, per joint
        f = laws.force(objs, delta)
        # A face pushed past its rest position meets a stiff stop (no joint
        # limit, so the solver keeps only the contacts).
        stop = 10.0 * jnp.minimum(delta, 0.0)  # 10 N/mm
        return -(f + stop)

    def touch(self, sensordata):
        """The platform's force channel: mean of the pad sensors [N]."""
        return jnp.mean(sensordata)

    def joint_load(self, qfrc_constraint):
        """Physics platforms' force channel [N]: the constraint load on the
        actuated joints (gripper: mean of both fingers; finger: hinge torque
        over ``lever``), read at the start-of-step state like the touch sensor."""
        load = -qfrc_constraint[jnp.asarray(self.dof_act)]
        if self.name == "gripper":
            return jnp.mean(load)
        return load[0] / self.lever

    # ------------------------------------------------------------ control
    def servo(self, d, ref, vref):
        """Actuator controls that drive the displacement to ``ref`` (model units).

        Position servo ``kp (ref - q)`` with two feedforwards: the joint
        damping times the reference velocity (so a constant-speed press has no
        lag) and the previous step's constraint force on the actuated joints
        (load compensation, what a joint torque sensor reads), so the servo
        settles exactly on its target whatever the object's stiffness.  The
        joint damping (integrated implicitly) is the D term.
        """
        idx = jnp.asarray(self.dof_act)
        load = -d.qfrc_constraint[idx]
        q = d.qpos[jnp.asarray(self.qpos_act)]
        if self.name == "gripper":
            u = self.kp * (0.5 * ref - q) + self.kd * 0.5 * vref + load
            return jnp.clip(u, -self.effort_max, self.effort_max)
        tau = self.kp * (ref - q[0]) + self.kd * vref + load[0]
        return finger_tensions(self, tau)

    def at_rest(self, qvel, xp=jnp, limit=None):
        """Physics: whether the robot's joint and every pin (and the gripper's
        floating object) move slower than ``rest_speed`` [m/s; the finger's
        hinge at its pad, over ``lever``].  The settling rule of every reach
        and held reading: a pin's damper then adds at most ``d_pin ·
        rest_speed`` (0.8 mN on the stiffest pins) to the force it carries.
        ``qvel``: ``[..., nv]`` (``xp``: ``jax.numpy`` or ``numpy``); ``limit``: another speed
        [m/s] than ``rest_speed``."""
        limit = self.rest_speed if limit is None else limit
        lay = self.layout
        bed = xp.abs(qvel[..., np.asarray(lay.pin_dof + lay.obj_dof)])
        arm = self.lever if self.name == "finger" else 1.0
        act = xp.abs(qvel[..., np.asarray(self.dof_act)]) * arm
        return (xp.max(bed, axis=-1) <= limit) & (xp.max(act, axis=-1) <= limit)

    def saturated(self, ctrl):
        """Whether an actuator command is at (within 1 % of) its limit.

        A reach whose target needs more force than the actuators give stalls
        a few µm short of it with the command clipped at the limit (it
        chatters just below, hence the 1 %); :mod:`sims.program` stops such a
        reach after ``stall_steps`` instead of waiting out its step budget.
        """
        if self.name == "gripper":
            return jnp.any(jnp.abs(ctrl) >= 0.99 * self.effort_max)
        return jnp.any(ctrl >= 0.99 * self.tension_max)


def finger_tensions(plat: Platform, tau, co_contraction=None):
    """Opponent split of a joint torque into two pull-only tensions (N).

    ``A1 = K + max(τ, 0) / r`` (agonist, flexion), ``A2 = K + max(-τ, 0) / r``
    (antagonist); both clipped to ``[0, tension_max]``.  K (co-contraction)
    sets the common tension without moving the joint (paper Section 3.2).
    """
    k = plat.co_contraction if co_contraction is None else co_contraction
    a1 = k + jnp.maximum(tau, 0.0) / plat.moment_arm
    a2 = k + jnp.maximum(-tau, 0.0) / plat.moment_arm
    return jnp.clip(jnp.stack([a1, a2]), 0.0, plat.tension_max)


_DEFAULTS = {
    "gripper": dict(
        unit="mm",
        scale=1000.0,
        press_speed=100.0,
        press_speed_max=250.0,
        speed_travel=5.0,
        speed_force=10.0,
        stroke=25.0,
        force_limit=40.0,
        kp=7100.0,
        effort_max=60.0,
        stop_accel=3000.0,
        contact_force=0.05,
        co_contraction=0.0,
        moment_arm=0.0,
        tension_max=0.0,
        k_stable=40.0,
        chunk=128,
        max_steps=600,
        settle_steps=10,
        stall_steps=20,
        joints_act=("finger_l", "finger_r"),
        joints_obj=("face_l", "face_r"),
        obj_gain=2000.0,
    ),
    "finger": dict(
        unit="deg",
        scale=float(180.0 / np.pi),
        press_speed=57.29578,
        press_speed_max=143.23945,
        speed_travel=5.0,
        speed_force=10.0,
        stroke=15.0,
        force_limit=25.0,
        kp=71.0,
        effort_max=0.0,
        stop_accel=1719.0,
        contact_force=0.05,
        co_contraction=2.0,
        moment_arm=0.01,
        tension_max=300.0,
        k_stable=40.0,
        chunk=128,
        max_steps=600,
        settle_steps=10,
        stall_steps=20,
        joints_act=("hinge",),
        joints_obj=("plate",),
        obj_gain=1000.0,
    ),
}


# Physics platforms: the same robot constants; a cap on any press's steps (a held
# press's own budget follows from its job, sims.program.held_budget) and the budget
# of a reach or a moving press; the speed below which the robot's joint and the
# pins count as at rest; the slot pool (sims.pool), as a held press of a
# viscoelastic bed takes ~4x the steps of a foam one.
_PHYSICS = {"max_steps": 40000, "moving_steps": 1500, "rest_speed": 1e-3, "schedule": "pool"}


@functools.cache
def _load_cached(
    name: str, overrides: tuple, objects: str = "law", grid: tuple = (), with_mjx: bool = True
) -> Platform:
    if with_mjx:
        mujoco, mjx = _import_mjx()
    else:
        import mujoco
    cfg = dict(_DEFAULTS[name])
    extra = {}
    over = dict(overrides)
    timestep = over.pop("timestep", None)
    if objects == "physics":
        mj = scene.mj_model(name, grid)
        layout = scene.layout_of(mj, name, grid)
        cfg.update(_PHYSICS)
        if timestep is not None:  # the same physics on a finer step: step counts scale
            mj = mujoco.MjModel.from_xml_string(scene.scene_xml(name, grid))
            ratio = float(mj.opt.timestep) / float(timestep)
            mj.opt.timestep = float(timestep)
            for k in ("max_steps", "moving_steps", "settle_steps", "stall_steps"):
                cfg[k] = int(round(cfg[k] * ratio))
        cfg["joints_obj"] = tuple(f"pin{i}" for i in range(layout.pins))
        cfg["obj_gain"] = 1000.0
        extra = dict(objects="physics", grid=grid, layout=layout)
        if name == "finger":
            extra["lever"] = float(scene.APEX["finger"][0])
    else:
        mj = mujoco.MjModel.from_xml_path(os.path.join(_HERE, f"{name}.xml"))
    if objects == "physics":  # a pin bed has ~50 DoFs and 25 contacts per object
        # CPU: 6 per vmap (the gripper's program with 16 per vmap hung in
        # XLA:CPU's execution, idle, in two processes; 6 ran every test)
        cfg["chunk"] = 6
        cfg["batch"] = 48  # 8 jobs per slot of the pool
    if jax.default_backend() != "cpu":  # one big vmap per chunk on an accelerator
        # physics: a pool of 4,096 slots (the finger's: 6,144) narrowing to 256 as its queue
        # drains (sims.pool: a step costs ~0.5 ms at any width plus ~0.3 us a world, so the
        # queue's tail steps ~3x cheaper on 256 slots; benchmarks.physics_speed measures the
        # widths; on an H100 the finger's held Fig. 6 ran its acquisitions and force reaches
        # 7 % faster on 6,144 slots than on 4,096, and slower on 8,192: benchmarks/PHYSICS.md)
        # and up to 131,072 jobs a call: a pool never runs its padding, and the more jobs one
        # queue holds the less its tail weighs (a Fig. 6 sweep's three seeds of 4,096
        # objects run as one queue, and so do its ~68,000 force reaches)
        slots = 6144 if name == "finger" else 4096
        cfg["chunk"] = 16384 if objects == "law" else slots
        cfg["batch"] = 0 if objects == "law" else 131072
        if objects == "physics":
            cfg["narrow"] = (256,)
    cfg.update(over)
    ja, jo = cfg.pop("joints_act"), cfg.pop("joints_obj")
    kd = float(mj.dof_damping[int(mj.joint(ja[0]).dofadr[0])])
    return Platform(
        name=name,
        mj_model=mj,
        model=impl_put_model(mjx, mj, cfg.get("impl", "jax")) if with_mjx else None,
        dt=float(mj.opt.timestep),
        kd=kd,
        qpos_act=tuple(int(mj.joint(j).qposadr[0]) for j in ja),
        qpos_obj=tuple(int(mj.joint(j).qposadr[0]) for j in jo),
        dof_act=tuple(int(mj.joint(j).dofadr[0]) for j in ja),
        dof_obj=tuple(int(mj.joint(j).dofadr[0]) for j in jo),
        **cfg,
        **extra,
    )


def widths_of(slots) -> tuple[int, ...]:
    """A slot pool's widths (:func:`sims.pool.run_pool`, :attr:`Platform.narrow`): ``slots``
    an integer (one width) or a strictly decreasing tuple of positive integers."""
    ws = (int(slots),) if isinstance(slots, (int, np.integer)) else tuple(int(w) for w in slots)
    if not ws or any(w < 1 for w in ws) or any(a <= b for a, b in zip(ws, ws[1:])):
        raise ValueError(
            f"a pool's slots are a positive integer or strictly decreasing widths, got {slots!r}."
        )
    return ws


def load(name: str, objects: str = "law", grid=(5, 5), **overrides) -> Platform:
    """Load a platform by name.

    Args:
      name: ``"gripper"`` or ``"finger"``.
      objects: ``"law"`` (objects of :mod:`stiffjax.laws`, a force through
        ``qfrc_applied``) or ``"physics"`` (pin beds of
        :mod:`sims.physical`, whose force comes from MuJoCo's physics).
      grid: physics only, pins per side of the bed (odd, 3..9).
      overrides: any :class:`Platform` constant (e.g. ``press_speed=50.0``,
        ``chunk=1024`` on a GPU, ``schedule="chunks"`` or ``"pool"``: how
        :func:`sims.program.run` runs a batch, ``"pool"`` the physics
        default); physics only: ``timestep`` [s], the same
        model on another step (step budgets, settle and stall windows and
        holds scale with it; the accuracy check of the benchmark).

    Returns:
      A :class:`Platform` (cached: the same arguments give the same object,
      hence the same compiled programs).

    Raises:
      ValueError: unknown platform name, object source, grid or constant.
    """
    return _load_cached(*_checked(name, objects, grid, overrides))


def _checked(name, objects, grid, overrides) -> tuple:
    """:func:`load`'s arguments validated: ``(name, overrides, objects, grid)`` as
    :func:`_load_cached` takes them."""
    if name not in PLATFORMS:
        fail(f"unknown platform {name!r}: choose one of {PLATFORMS}.")
    if objects not in ("law", "physics"):
        fail(f"objects must be 'law' or 'physics', got {objects!r}.")
    grid = check_grid(grid) if objects == "physics" else ()
    allowed = set(_DEFAULTS[name]) - {"joints_act", "joints_obj", "obj_gain"}
    allowed |= {"schedule", "batch", "narrow"}
    if objects == "physics":
        allowed |= {"timestep", "rest_speed", "stop_wait", "impl"}
    bad = set(overrides) - allowed
    if bad:
        fail(
            f"unknown platform setting(s) {sorted(bad)} for {name!r}: choose from "
            f"{sorted(allowed)}."
        )
    if "schedule" in overrides and overrides["schedule"] not in ("chunks", "pool"):
        fail(f"schedule must be 'chunks' or 'pool', got {overrides['schedule']!r}.")
    if "impl" in overrides:
        if overrides["impl"] not in IMPLS:
            fail(f"impl must be one of {IMPLS}, got {overrides['impl']!r}.")
        if overrides["impl"] == "warp" and overrides.get("schedule", "pool") != "pool":
            fail("impl='warp' runs the pool schedule only (sims.impl): drop schedule='chunks'.")
    if "narrow" in overrides:
        try:
            ws = widths_of(tuple(overrides["narrow"])) if len(overrides["narrow"]) else ()
        except (TypeError, ValueError):
            ws = None
        if ws is None:
            fail(
                "narrow must be strictly decreasing positive pool widths, e.g. (512, 128), got "
                f"{overrides['narrow']!r}."
            )
        overrides = {**overrides, "narrow": ws}
    for k, v in overrides.items():
        if k in ("schedule", "impl", "narrow"):
            continue
        if not np.isfinite(v) or v <= 0 and k not in ("co_contraction",):
            fail(f"platform setting {k} must be finite and positive, got {v!r}.")
    return name, tuple(sorted(overrides.items())), objects, grid


def load_for_c(name: str, grid=(5, 5), **overrides) -> Platform:
    """The physics platform ``load(name, "physics", grid, **overrides)`` without its MJX
    model (``model=None``; MJX is not imported): its constants and MuJoCo model, for
    MuJoCo C alone (:mod:`sims.cpress`, a :mod:`sims.cworker` process).  Validated as
    :func:`load`; any MJX call on it fails."""
    return _load_cached(*_checked(name, "physics", grid, overrides), with_mjx=False)


def physics_step(plat: Platform, d, objs, ctrl, model=None):
    """One MJX step: apply the object's law (law objects) and the controls, integrate.

    The touch sensor (law objects) or the joint load (physics objects) is
    evaluated inside the step at the *start-of-step* positions, so the
    returned ``theta``/``delta`` (read before the step) and ``force`` belong
    to the same instant.

    Args:
      plat: the platform.
      d: ``mjx.Data`` of one object.
      objs: that object's :class:`stiffjax.laws.Objects` or
        :class:`sims.types.PhysicsObjects` (one object's fields).
      ctrl: ``[nu]`` actuator controls (N for both platforms).
      model: physics objects: the object's ``mjx.Model``
        (:func:`sims.scene.object_model`; built here when not given).

    Returns:
      ``(new data, StepOut)``.
    """
    _, mjx = _import_mjx()
    theta = plat.displacement(d.qpos)
    delta = plat.object_deformation(d.qpos)
    if plat.physics:
        m = object_model(plat, objs) if model is None else model
        d = mjx.step(m, d.replace(ctrl=ctrl))
        return d, StepOut(theta, plat.joint_load(d.qfrc_constraint), delta)
    qfrc = (
        jnp.zeros_like(d.qfrc_applied)
        .at[jnp.asarray(plat.dof_obj)]
        .set(plat.object_force(objs, d.qpos))
    )
    d = d.replace(ctrl=ctrl, qfrc_applied=qfrc)
    d = mjx.step(plat.model, d)
    return d, StepOut(theta, plat.touch(d.sensordata), delta)


def press_speeds(plat: Platform, objs):
    """Each object's press speed [API units / s].

    ``press_speed · clip(δ(speed_force) / speed_travel, 1, press_speed_max /
    press_speed)`` (never below ``press_speed``), δ the object's deformation
    [mm] at ``speed_force``: an object softer than ``speed_travel`` presses
    proportionally faster, so it meets the force rate of one just
    ``speed_travel`` soft and takes about as many steps (the reading's
    dynamic errors follow the force rate; see the module notes for what
    follows the speed).  The speed depends on the object alone, never on the
    requested levels, so every press and reach of an object moves alike up
    to contact (the same θ_0: a learning curve, an acquisition, a ground
    truth and the reaches that check it agree).  Pure; works on batches.

    Physics objects all press at ``press_speed``: no law gives their
    compliance (change it with ``sims.load(..., press_speed=...)``).
    """
    if plat.physics:
        return jnp.full(jnp.shape(objs.family), plat.press_speed, jnp.float32)
    travel = laws.displacement(objs, plat.speed_force)
    ratio = jnp.clip(
        travel / plat.speed_travel, 1.0, max(1.0, plat.press_speed_max / plat.press_speed)
    )
    return plat.press_speed * ratio


def initial_data(plat: Platform, speed=None):
    """The start state of a press.  Physics objects: at rest, the pad touching
    the bed at zero force.  Law objects (a warm start): pad touching the
    object at zero force, pad *and object face* already moving inward at the press speed
    (``speed`` [API units / s], default ``plat.press_speed``; the press
    program passes the object's :func:`press_speeds`).

    The object's face is massless in reality; its simulated mass is only
    there for the integrator.  Giving it the pad's velocity at first contact
    is what a massless face would have, so the press runs at constant speed
    from the first step with no inertial force in the reading (an
    accelerating start would add m·a to the first, smallest forces).
    """
    _, mjx = _import_mjx()
    if plat.impl == "warp":  # one world's Data (the pool joins a batch's contact arrays)
        d = impl_make_data(mjx, plat.mj_model, 1)
    else:
        d = mjx.make_data(plat.model)
    v = (plat.press_speed if speed is None else speed) / plat.scale  # model units / s
    # Pads start 10 nm into the object (a few mN): the contact is in the
    # solver from the first step, so the face cannot coast ahead of the pad.
    qpos = d.qpos.at[jnp.asarray(plat.qpos_act)].set(1e-8 if plat.name == "gripper" else 1e-7)
    qvel = d.qvel
    if plat.physics:
        # A pin bed rests at q = 0 (its springs carry the pins' weight): robot
        # and bed start at rest, the pad touching the middle pin; a press
        # first settles onto the object's contact point (sims.program).
        return d.replace(qpos=qpos)
    if plat.name == "gripper":
        qvel = qvel.at[jnp.asarray(plat.dof_act + plat.dof_obj)].set(0.5 * v)
    else:
        tip = 0.1  # fingertip radius from the hinge [m]
        qvel = qvel.at[plat.dof_act[0]].set(v).at[plat.dof_obj[0]].set(v * tip)
    return d.replace(qpos=qpos, qvel=qvel)
