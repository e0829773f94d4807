"""Physics objects: pin beds whose stiffness comes from MuJoCo's contact solver.

A physics object is a bed of ``rows x cols`` spring-loaded pins pressed by
the platform's rounded pad (a sphere of radius ``pad_radius``).  No force
law is evaluated anywhere while it is pressed: every force is what MuJoCo's
passive elements and its contact solver (friction on, condim 3; gravity on)
produce, and the platform reads it from the constraint force on its
actuated joint (what a joint torque sensor reads).

Every pin is a body on a slide joint along the press axis with a sphere head
(radius 1.2 mm, pitch 3 mm, 1 g) that only the pad touches (explicit contact
pairs, friction 0.5).  Its passive elements, all plain MuJoCo:

* the pin's joint spring ``k_pin`` and damper ``d_pin`` (``jnt_stiffness``,
  ``dof_damping``), preloaded to carry the pin's own weight
  (``qpos_spring = -m g_axis / k_pin``), so the bed rests at q = 0 under
  gravity;
* a *layer* tendon on the pin joint alone, stiffness ``k_layer``, with a
  dead band ``[-1 m, gap]`` (``tendon_lengthspring``): a stiffer layer the
  pin meets after travelling ``gap``;
* an *arm* tendon ``q_pin - q_node`` of stiffness ``k_arm`` to an internal
  node (a slide joint with damper ``c_arm``, armature 1 g, gravity
  compensated): a spring and damper in series, in parallel with the pin's
  spring, i.e. a standard linear solid;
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
  truth is the force after a hold of ``HOLD_S[viscoelastic]`` (0.2 s, at least
  5 relaxation times) at the target displacement.

Parameters are drawn from a ``jax.random`` key.  The pin stiffness scale of
an object is set from a *nominal* indentation ``delta_nominal`` (log-uniform
in ``delta_range``, mm at ``f_ref``) through the rigid-pad engagement
geometry, only to spread the draw over soft foam .. stiff rubber; the
simulated curve differs from that design estimate (contact compliance,
coupling, friction, pad and pin dynamics), and nothing downstream uses it
except the baselines' in/out-of-envelope grouping.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from stiffjax.validate import StiffjaxInputError, family_names, is_concrete

FAMILIES = ("foam", "layered", "viscoelastic")
# Family codes continue stiffjax.laws' (0 power, 1 exponential, 2 linear), so
# one code means one family across object sources.
FOAM, LAYERED, VISCOELASTIC = 3, 4, 5
CODES = {"foam": FOAM, "layered": LAYERED, "viscoelastic": VISCOELASTIC}
# Hold before a reach reads its force [s] (the ground-truth definition).
HOLD_S = {FOAM: 0.0, LAYERED: 0.0, VISCOELASTIC: 0.2}

PITCH = 0.003  # pin spacing [m]
HEAD = 0.0012  # pin head radius [m]
PIN_MASS = 0.001  # [kg]
NODE_ARMATURE = 0.001  # inertia of the internal node of the arm [kg]
FRICTION = 0.5  # pad-pin sliding friction (condim 3)
GRAVITY = 9.81
GRID_RANGE = (3, 9)  # odd pin counts per side: the pad's apex sits on the middle pin

# Parameter ranges of make_objects (the defaults) and the hard limits a
# given object must respect (stable at the 1 ms step, see check_objects).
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


class PhysicsObjects(NamedTuple):
    """A batch of pin beds (leading axis ``[n]``; pin fields ``[n, pins]``, SI units).

    Attributes:
      family: int32 code (3 foam, 4 layered, 5 viscoelastic).
      k_pin: pin joint stiffness [N/m].
      d_pin: pin joint damping [N s/m].
      k_layer: layer tendon stiffness [N/m] (0: no second layer).
      gap: layer dead band: pin travel before the layer engages [m].
      k_arm: arm tendon stiffness [N/m] (0: no viscoelastic arm).
      c_arm: damping of the arm's internal node [N s/m].
      k_couple: stiffness of the neighbour coupling tendons [N/m].
      pad_radius: radius of the pressing pad [m].
      delta_nominal: the design indentation at ``f_ref`` [mm] the draw aimed at
        (a label for grouping, never used by the physics).
    """

    family: jax.Array
    k_pin: jax.Array
    d_pin: jax.Array
    k_layer: jax.Array
    gap: jax.Array
    k_arm: jax.Array
    c_arm: jax.Array
    k_couple: jax.Array
    pad_radius: jax.Array
    delta_nominal: jax.Array


PIN_FIELDS = ("k_pin", "d_pin", "k_layer", "gap", "k_arm", "c_arm")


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


# ---------------------------------------------------------------- MJCF
_ROBOT = {
    # Same robot as sims/gripper.xml and sims/finger.xml (masses, damping,
    # actuators, contact softness), gravity compensated like a real arm.
    "gripper": """
    <body name="finger_l" pos="-0.025 0 0" gravcomp="1">
      <joint name="finger_l" type="slide" axis="1 0 0" damping="75"/>
      <inertial pos="0 0 0" mass="0.2" diaginertia="1e-5 1e-5 1e-5"/>
      <geom name="pad" type="sphere" pos="-0.007 0 0" size="0.012" rgba="0.2 0.4 0.8 1"/>
      <geom name="arm_l" type="capsule" fromto="-0.03 0 0 -0.03 0 0.05" size="0.003"
            rgba="0.5 0.5 0.5 1"/>
    </body>
    <body name="finger_r" pos="0.025 0 0" gravcomp="1">
      <joint name="finger_r" type="slide" axis="-1 0 0" damping="75"/>
      <inertial pos="0 0 0" mass="0.2" diaginertia="1e-5 1e-5 1e-5"/>
      <geom name="pad_r" type="sphere" size="0.005" rgba="0.2 0.4 0.8 1"/>
      <geom name="arm_r" type="capsule" fromto="0.004 0 0 0.004 0 0.05" size="0.003"
            rgba="0.5 0.5 0.5 1"/>
    </body>""",
    "finger": """
    <body name="finger" pos="0 0 0" gravcomp="1">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.75"/>
      <inertial pos="0.1 0 0" mass="0.2" diaginertia="1e-6 1e-6 1e-6"/>
      <geom name="link" type="capsule" fromto="0 0 0 0.092 0 0" size="0.006"
            rgba="0.5 0.5 0.5 1"/>
      <geom name="pad" type="sphere" pos="0.1 0 0" size="0.008" rgba="0.2 0.4 0.8 1"/>
    </body>""",
}
_ACTUATORS = {
    "gripper": """
    <motor name="grip_l" joint="finger_l" ctrlrange="-60 60"/>
    <motor name="grip_r" joint="finger_r" ctrlrange="-60 60"/>""",
    "finger": """
    <motor name="agonist" joint="hinge" gear="0.01" ctrlrange="0 300"/>
    <motor name="antagonist" joint="hinge" gear="-0.01" ctrlrange="0 300"/>""",
}
# Reference pad radius of the model file; an object's own radius is set by
# batching geom_size, with geom_pos moved so the pad's apex stays put (the
# pad is off its body's origin in the file: MuJoCo skips geom_pos for a geom
# compiled in its body's frame).
PAD_RADIUS0 = {"gripper": 0.012, "finger": 0.008}
# Where the pad's apex is at the start pose (world frame) and the press axis.
APEX = {"gripper": (-0.020, 0.0, 0.0), "finger": (0.1, 0.0, -0.008)}
AXIS = {"gripper": (1.0, 0.0, 0.0), "finger": (0.0, 0.0, -1.0)}
# Pad contacts: friction on (condim 3, sliding friction FRICTION) on an
# elliptic friction cone, so a contact's normal compliance is its solref /
# solimp alone: with MuJoCo's pyramidal cone the normal rows are regularised
# by 2 mu^2 R, and the settled force at a fixed angle fell 31-59 % between
# mu = 0.25 and 1.0 with no friction force acting (MuJoCo C, finger,
# 3 objects); on the elliptic cone it is the same to 1e-6.  Time constant
# 3 ms, impedance 0.97-0.995: the pad sinks into the pins 0.01-0.36 mm at
# 1.5 deg of the finger (0.5-15 N, 6 objects), 5x less than 6 ms / 0.9-0.95;
# stiffer contacts (2 ms, 0.99-0.999) make a moving press's reading chatter
# by up to 2.6 N.  docs/simulation.md states the penetration per family.
CONE = "elliptic"
SOLREF = (0.003, 1.0)
SOLIMP = (0.97, 0.995, 0.001)
_CONTACT = (
    'condim="3" friction="{f} {f} 0.005 0.0001 0.0001" '
    f'solref="{SOLREF[0]:g} {SOLREF[1]:g}" solimp="{SOLIMP[0]:g} {SOLIMP[1]:g} {SOLIMP[2]:g}"'
)


def scene_xml(platform: str, grid=(5, 5)) -> str:
    """The MJCF of ``platform`` (``"gripper"`` | ``"finger"``) pressing a pin bed of ``grid``.

    Gripper: the bed is the left face of a floating object (a body on a
    slide joint along the closing axis, 20 g) whose rigid back (a 30 mm
    sphere) meets the right pad, so both fingers squeeze it.  Finger: the
    bed lies under the fingertip, fixed to the world, pins sliding down.
    """
    if platform not in _ROBOT:
        fail(f"unknown platform {platform!r}: choose 'gripper' or 'finger'.")
    offs = pin_offsets(grid)
    ax = np.array(AXIS[platform])
    apex = np.array(APEX[platform])
    head0 = apex + HEAD * ax  # middle pin's head centre, touching the apex
    pins, nodes, tendons, pairs = [], [], [], []
    axis_s = " ".join(f"{a:g}" for a in ax)
    for i, (a, b) in enumerate(offs):
        lateral = np.array([0.0, a, b]) if platform == "gripper" else np.array([a, b, 0.0])
        p = head0 + lateral
        pos = " ".join(f"{x:.6g}" for x in p)
        rod = " ".join(f"{x:g}" for x in 0.006 * ax)
        pins.append(
            f'<body name="pin{i}" pos="{pos}">'
            f'<joint name="pin{i}" type="slide" axis="{axis_s}" stiffness="100" damping="0.05"/>'
            f'<inertial pos="0 0 0" mass="{PIN_MASS}" diaginertia="1e-8 1e-8 1e-8"/>'
            f'<geom name="head{i}" type="sphere" size="{HEAD}" rgba="0.9 0.6 0.3 1"/>'
            f'<geom name="rod{i}" type="capsule" fromto="0 0 0 {rod}" '
            f'size="0.0005" rgba="0.7 0.7 0.7 1"/></body>'
        )
        npos = " ".join(f"{x:.6g}" for x in p + 0.012 * ax)
        nodes.append(
            f'<body name="node{i}" pos="{npos}" gravcomp="1">'
            f'<joint name="node{i}" type="slide" axis="{axis_s}" damping="1" '
            f'armature="{NODE_ARMATURE}"/>'
            f'<inertial pos="0 0 0" mass="1e-6" diaginertia="1e-12 1e-12 1e-12"/></body>'
        )
        tendons.append(
            f'<fixed name="layer{i}" stiffness="0" springlength="-1 0.001">'
            f'<joint joint="pin{i}" coef="1"/></fixed>'
        )
        tendons.append(
            f'<fixed name="arm{i}" stiffness="0" springlength="0 0">'
            f'<joint joint="pin{i}" coef="1"/><joint joint="node{i}" coef="-1"/></fixed>'
        )
        pairs.append(f'<pair geom1="pad" geom2="head{i}" {_CONTACT.format(f=FRICTION)}/>')
    for k, (i, j) in enumerate(neighbour_pairs(grid)):
        tendons.append(
            f'<fixed name="couple{k}" stiffness="0" springlength="0 0">'
            f'<joint joint="pin{i}" coef="1"/><joint joint="pin{j}" coef="-1"/></fixed>'
        )
    bed = "\n      ".join(pins + nodes)
    if platform == "gripper":
        body = f"""
    <body name="object" pos="0 0 0">
      <joint name="object" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="0.02" diaginertia="1e-6 1e-6 1e-6"/>
      <geom name="back" type="sphere" pos="0.005 0 0" size="0.015" rgba="0.9 0.6 0.3 0.5"/>
      {bed}
    </body>"""
        pairs.append(f'<pair geom1="pad_r" geom2="back" {_CONTACT.format(f=FRICTION)}/>')
    else:
        body = f"""
    <body name="bed" pos="0 0 0">
      {bed}
    </body>"""
    return f"""<mujoco model="stiffjax_{platform}_pinbed">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -{GRAVITY}" solver="Newton"
          iterations="8" ls_iterations="4" tolerance="1e-8" cone="{CONE}">
    <flag frictionloss="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0" condim="3"/>
  </default>
  <worldbody>{_ROBOT[platform]}{body}
  </worldbody>
  <tendon>
    {chr(10).join("    " + t for t in tendons).strip()}
  </tendon>
  <contact>
    {chr(10).join("    " + p for p in pairs).strip()}
  </contact>
  <actuator>{_ACTUATORS[platform]}
  </actuator>
</mujoco>
"""


@dataclasses.dataclass(frozen=True)
class Layout:
    """Indices of a pin-bed scene (static; hashable, part of the platform's key).

    Attributes:
      grid: ``(rows, cols)``.
      pin_jnt, pin_qpos, pin_dof: the pins' joints, qpos and dof addresses.
      node_dof: the arm nodes' dof addresses.
      obj_qpos, obj_dof: the gripper's floating object (empty on the finger).
      layer_ten, arm_ten, couple_ten: tendon ids.
      pad_geom: the pad's geom id.
      axis_gravity: gravity along the press axis [m/s²] (the pins' preload).
      pad_axis: the pad's press axis in its body frame (geom_pos moves along it).
    """

    grid: tuple
    pin_jnt: tuple
    pin_qpos: tuple
    pin_dof: tuple
    node_dof: tuple
    obj_qpos: tuple
    obj_dof: tuple
    layer_ten: tuple
    arm_ten: tuple
    couple_ten: tuple
    pad_geom: int
    axis_gravity: float
    pad_axis: tuple
    pad_radius0: float

    @property
    def pins(self) -> int:
        return len(self.pin_jnt)


def layout_of(mj, platform: str, grid) -> Layout:
    """The :class:`Layout` of a compiled pin-bed scene."""
    grid = check_grid(grid)
    n = grid[0] * grid[1]
    jn = [mj.joint(f"pin{i}") for i in range(n)]
    nd = [mj.joint(f"node{i}") for i in range(n)]
    obj = (mj.joint("object"),) if platform == "gripper" else ()
    g = np.asarray(mj.opt.gravity, np.float64)
    # the finger's pad presses along -z at the start pose, and moves along its
    # body's -z when rotated; the gripper's along +x of its finger body
    pad_axis = (-1.0, 0.0, 0.0) if platform == "gripper" else (0.0, 0.0, 1.0)
    return Layout(
        grid=grid,
        pin_jnt=tuple(int(j.id) for j in jn),
        pin_qpos=tuple(int(j.qposadr[0]) for j in jn),
        pin_dof=tuple(int(j.dofadr[0]) for j in jn),
        node_dof=tuple(int(j.dofadr[0]) for j in nd),
        obj_qpos=tuple(int(j.qposadr[0]) for j in obj),
        obj_dof=tuple(int(j.dofadr[0]) for j in obj),
        layer_ten=tuple(int(mj.tendon(f"layer{i}").id) for i in range(n)),
        arm_ten=tuple(int(mj.tendon(f"arm{i}").id) for i in range(n)),
        couple_ten=tuple(
            int(mj.tendon(f"couple{k}").id) for k in range(len(neighbour_pairs(grid)))
        ),
        pad_geom=int(mj.geom("pad").id),
        axis_gravity=float(g @ np.array(AXIS[platform])),
        pad_axis=pad_axis,
        pad_radius0=PAD_RADIUS0[platform],
    )


# The model fields a physics object sets (the batched fields of the MJX
# model; per-simulation fields of mujoco.batch on the C side).
MODEL_FIELDS = (
    "jnt_stiffness",
    "qpos_spring",
    "dof_damping",
    "tendon_stiffness",
    "tendon_lengthspring",
    "geom_size",
    "geom_pos",
    "geom_rbound",
)


def model_fields(layout: Layout, base: dict, objs: PhysicsObjects, xp=jnp) -> dict:
    """The per-object values of :data:`MODEL_FIELDS` for one object.

    Args:
      layout: the scene's :class:`Layout`.
      base: the model's own values of :data:`MODEL_FIELDS` (arrays).
      objs: one object (scalar family/pad fields, ``[pins]`` pin fields).
      xp: ``jax.numpy`` (traced, for MJX) or ``numpy`` (MuJoCo C).

    Returns:
      ``{field: array}`` of the model's field shapes.
    """

    def put(a, idx, v):
        idx = np.asarray(idx)  # a row index or a vector of them
        if xp is np:
            a = np.array(a, np.float64, copy=True)
            a[idx] = v
            return a
        return a.at[idx].set(v)

    k_pin = objs.k_pin
    out = {}
    out["jnt_stiffness"] = put(base["jnt_stiffness"], layout.pin_jnt, k_pin)
    out["qpos_spring"] = put(
        base["qpos_spring"], layout.pin_qpos, -PIN_MASS * layout.axis_gravity / k_pin
    )
    damping = put(base["dof_damping"], layout.pin_dof, objs.d_pin)
    out["dof_damping"] = put(damping, layout.node_dof, objs.c_arm)
    stiff = put(base["tendon_stiffness"], layout.layer_ten, objs.k_layer)
    stiff = put(stiff, layout.arm_ten, objs.k_arm)
    n_couple = len(layout.couple_ten)
    out["tendon_stiffness"] = put(
        stiff, layout.couple_ten, xp.broadcast_to(objs.k_couple, (n_couple,))
    )
    ls = base["tendon_lengthspring"]
    top = put(ls[:, 1], layout.layer_ten, objs.gap)
    out["tendon_lengthspring"] = xp.stack([ls[:, 0], top], axis=1)
    g = layout.pad_geom
    r = objs.pad_radius
    size = base["geom_size"]
    # the pad's radius only: its row keeps the sphere's unused size entries
    out["geom_size"] = put(size, g, xp.concatenate([xp.reshape(r, (1,)), size[g, 1:]]))
    # keep the apex where the model file has it: the centre moves back by r - r0
    pos = base["geom_pos"]
    shift = (r - layout.pad_radius0) * np.asarray(layout.pad_axis)
    out["geom_pos"] = put(pos, (g,), pos[g] + shift)
    out["geom_rbound"] = put(base["geom_rbound"], g, r)
    return out


def base_fields(model) -> dict:
    """The :data:`MODEL_FIELDS` of an ``mjx.Model`` or ``mujoco.MjModel``."""
    return {f: getattr(model, f) for f in MODEL_FIELDS}


def hold_steps(family, dt: float):
    """Steps a reach holds its target before it may settle (the truth's hold)."""
    steps = {code: int(round(h / dt)) for code, h in HOLD_S.items()}
    family = np.asarray(family)
    out = np.zeros(family.shape, np.int32)
    for code, s in steps.items():
        out = np.where(family == code, s, out)
    return out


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


def make_objects(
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
    check_objects(objs, grid=grid)
    return objs


def training_objects(n: int, families: Sequence[str] = FAMILIES, *, grid=(5, 5), **ranges):
    """``n`` training beds spread evenly over :func:`make_objects`' ranges (deterministic).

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


def check_objects(objs, name: str = "objs", grid=None) -> int:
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
            f"{name} must be sims.physical.PhysicsObjects (from sims.make_objects with physics "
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


@functools.cache
def mj_model(platform: str, grid=(5, 5)):
    """The compiled ``mujoco.MjModel`` of :func:`scene_xml` (cached)."""
    import mujoco

    return mujoco.MjModel.from_xml_string(scene_xml(platform, tuple(grid)))
