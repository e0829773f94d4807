"""The pin-bed scene: the MJCF a physics object is pressed in, and where its parameters go.

A physics object (:class:`sims.types.PhysicsObjects`, drawn in
:mod:`sims.physical`) is pressed in one scene per platform and bed size: the
platform's robot (the same masses, damping and actuators as ``sims/gripper.xml``
and ``sims/finger.xml``) over a bed of pins (:func:`scene_xml`), compiled once
(:func:`mj_model`).  Its indices are a :class:`sims.types.Layout`
(:func:`layout_of`); an object's parameters are the per-object values of
:data:`MODEL_FIELDS` (:func:`model_fields`, on ``jax.numpy`` for MJX and NumPy
for MuJoCo C), so one compiled model presses a batch of different objects
(:func:`object_model`).  A reach holds its target for the family's hold
(:data:`HOLD_S`, in steps at the platform's timestep:
:func:`sims.program.bind_jobs`) before it may settle: the ground truth's definition.
"""

from __future__ import annotations

import functools

import jax.numpy as jnp
import numpy as np

from .physical import (
    FOAM,
    GRAVITY,
    HEAD,
    LAYERED,
    NODE_ARMATURE,
    PIN_MASS,
    VISCOELASTIC,
    check_grid,
    fail,
    neighbour_pairs,
    pin_offsets,
)
from .types import Layout, PhysicsObjects

FRICTION = 0.5  # pad-pin sliding friction (condim 3)
# Hold before a reach reads its force [s] (the ground-truth definition).
HOLD_S = {FOAM: 0.0, LAYERED: 0.0, VISCOELASTIC: 0.2}

_ROBOT = {
    # Same robot as sims/gripper.xml and sims/finger.xml (masses, damping,
    # actuators, contact softness), its weight carried like a real arm's (the
    # scene's gravity is off: see scene_xml).
    "gripper": """
    <body name="finger_l" pos="-0.025 0 0">
      <joint name="finger_l" type="slide" axis="1 0 0" damping="75"/>
      <inertial pos="0 0 0" mass="0.2" diaginertia="1e-5 1e-5 1e-5"/>
      <geom name="pad" type="sphere" pos="-0.007 0 0" size="0.012" rgba="0.2 0.4 0.8 1"/>
      <geom name="arm_l" type="capsule" fromto="-0.03 0 0 -0.03 0 0.05" size="0.003"
            rgba="0.5 0.5 0.5 1"/>
    </body>
    <body name="finger_r" pos="0.025 0 0">
      <joint name="finger_r" type="slide" axis="-1 0 0" damping="75"/>
      <inertial pos="0 0 0" mass="0.2" diaginertia="1e-5 1e-5 1e-5"/>
      <geom name="pad_r" type="sphere" size="0.005" rgba="0.2 0.4 0.8 1"/>
      <geom name="arm_r" type="capsule" fromto="0.004 0 0 0.004 0 0.05" size="0.003"
            rgba="0.5 0.5 0.5 1"/>
    </body>""",
    "finger": """
    <body name="finger" pos="0 0 0">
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

    Gravity is switched off (``<flag gravity="disable"/>``) because it would act
    on nothing it does not cancel: the robot's links are weight-compensated, as
    a real arm's are; the arm nodes are weightless; each pin's weight along the
    press axis is a constant force that its spring's preload would carry, so
    without gravity the preload is zero and the equations are the same.  The
    gripper's slides are horizontal, so there gravity has no component along
    any joint.  MuJoCo C (float64) gives the same loads with gravity on
    (preloaded, compensated) and off to 4·10⁻⁹ N on finger beds pressed to
    5 N, and the same bits on the gripper; off, no step computes a gravity
    force (MuJoCo Warp launches its gravity-compensation kernel over every
    world, body and DoF whenever gravity is on).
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
            f'<body name="node{i}" pos="{npos}">'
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
    <flag frictionloss="disable" gravity="disable"/>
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


@functools.cache
def mj_model(platform: str, grid=(5, 5)):
    """The compiled ``mujoco.MjModel`` of :func:`scene_xml` (cached)."""
    import mujoco

    return mujoco.MjModel.from_xml_string(scene_xml(platform, tuple(grid)))


def layout_of(mj, platform: str, grid) -> Layout:
    """The :class:`Layout` of a compiled pin-bed scene."""
    grid = check_grid(grid)
    n = grid[0] * grid[1]
    jn = [mj.joint(f"pin{i}") for i in range(n)]
    nd = [mj.joint(f"node{i}") for i in range(n)]
    obj = (mj.joint("object"),) if platform == "gripper" else ()
    import mujoco

    off = mj.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY
    g = np.zeros(3) if off else np.asarray(mj.opt.gravity, np.float64)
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


def object_model(plat, objs: PhysicsObjects):
    """The ``mjx.Model`` of one physics object: the platform's pin-bed model
    (``plat``: a :class:`sims.platforms.Platform` loaded with ``objects="physics"``)
    with the object's parameters in :data:`MODEL_FIELDS`.

    Under ``vmap`` over objects those fields are batched and every other
    field is shared, so a batch of different objects runs as one program.
    """
    fields = model_fields(plat.layout, base_fields(plat.model), objs, jnp)
    if getattr(plat, "impl", "jax") == "warp":  # Warp's broadphase box of the pad (sims.impl)
        from .impl import pad_aabb

        fields["geom_aabb"] = pad_aabb(plat.model.geom_aabb, plat.layout.pad_geom, objs.pad_radius)
    return plat.model.tree_replace(fields)
