"""The types of a press: what goes in, what a step carries, what comes out.

Every press of :mod:`sims` is a run of one compiled program (:mod:`sims.program`)
over a batch of :class:`PressJob` (one per object) with one :class:`PressShared`;
each step of it (:mod:`sims.press`) carries a :class:`PressRecorder` and the
platform's physics step reports a :class:`StepOut`; a run returns a
:class:`PressResult`.  A physics object is a :class:`PhysicsObjects` (drawn in
:mod:`sims.physical`) pressed in a scene whose indices are a :class:`Layout`
(:mod:`sims.scene`).  :class:`Acquisition` is what :func:`sims.acquire` returns.

Field sizes are fixed (:data:`N_LEVELS`, :data:`N_TRUTH`, :data:`N_POS`), so a
program's only shape is its batch.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import numpy as np

from stiffjax.laws import Objects
from stiffjax.types import PositionPolicy

PRESS, REACH = 0, 1
MOVING, HELD = 0, 1  # physics presses: how the reading is taken (sims.acquire's ``sensing``)
SENSING = {"moving": MOVING, "held": HELD}

# Fixed program sizes: every call pads to these, so one compile serves all.
N_LEVELS = 64  # ΔF levels read from the measured force (curve points + force samples)
N_TRUTH = 8  # ΔF levels read from the true force (ground truth)
N_POS = 8  # position-control samples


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
      axis_gravity: gravity along the press axis [m/s²] (the pins' preload; 0: the scene's
        gravity is off, :func:`sims.scene.scene_xml`).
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


class PressJob(NamedTuple):
    """Per-object inputs of a program run (add a leading batch axis)."""

    objs: Objects | PhysicsObjects  # one object (stiffjax.laws or a pin bed)
    key: jax.Array  # [2] uint32 PRNG key (sensor noise)
    mode: jax.Array  # PRESS or REACH
    levels: jax.Array  # [N_LEVELS] ΔF levels on the measured force (+inf: unused)
    truth: jax.Array  # [N_TRUTH] ΔF levels on the true force (+inf: unused)
    n_pos: jax.Array  # int, position samples to take (<= N_POS)
    target: jax.Array  # reach: Δθ target from contact (API units)
    f_safe: jax.Array  # stop pressing above this true force [N]
    hold: jax.Array  # steps on target before a reach or a held reading may settle
    theta0: jax.Array  # physics: the object's contact position (API units from the start pose)
    sensing: jax.Array  # physics press: MOVING (read while pressing) or HELD (read settled)
    stop_dF: jax.Array  # held press: ΔF rise [N] aimed at between two settled readings
    budget: jax.Array  # int, steps this job may run (at most the program's budget)


class PressShared(NamedTuple):
    """Inputs shared by the whole batch (traced: changing them never recompiles)."""

    policy: PositionPolicy
    noise_std: jax.Array
    resolution: jax.Array
    saturation: jax.Array
    contact_force: jax.Array


class PressRecorder(NamedTuple):
    """Recorder state of one object (scan carry)."""

    t: jax.Array
    ref: jax.Array  # servo reference (model units)
    cont_m: jax.Array
    th0_m: jax.Array
    cont_t: jax.Array
    th0_t: jax.Array
    prev_th: jax.Array
    prev_fm: jax.Array
    prev_ft: jax.Array
    max_m: jax.Array
    max_t: jax.Array
    lev: jax.Array  # [N_LEVELS] Δθ at level crossings (NaN until crossed)
    tru: jax.Array  # [N_TRUTH]
    ps_i: jax.Array
    ps_target: jax.Array
    ps_dF: jax.Array  # [N_POS]
    ps_dth: jax.Array  # [N_POS]
    held: jax.Array  # consecutive steps on target (reach)
    settle: jax.Array  # settled steps counted in the window (reach, stops: press.settle_update)
    spike: jax.Array  # the last step was a forgiven one (press.settle_update)
    stall: jax.Array  # consecutive steps off target at the actuators' limit (reach)
    f_acc: jax.Array  # sum of the true force over those steps
    f_end: jax.Array  # reach: true force when settled [N]
    th_end: jax.Array  # reach: Δθ when settled
    delta_end: jax.Array  # reach: object deformation when settled [mm]
    done: jax.Array
    status: jax.Array
    steps: jax.Array  # steps used until done
    seek: jax.Array  # physics press: still settling onto the contact point (no readings yet)
    goal: jax.Array  # held press: Δθ of the current stop
    step: jax.Array  # held press: the last stop's increment of Δθ
    fm_acc: jax.Array  # held press: sum of the readings over the settled steps
    pt_dth: jax.Array  # held press: the last settled point (Δθ, reading ΔF, true ΔF)
    pt_fm: jax.Array
    pt_ft: jax.Array


class PressResult(NamedTuple):
    """Per-object outputs of a program run (leading batch axis)."""

    levels_dtheta: jax.Array  # [n, N_LEVELS]
    truth_dtheta: jax.Array  # [n, N_TRUTH]
    pos_dF: jax.Array  # [n, N_POS]
    pos_dtheta: jax.Array  # [n, N_POS]
    theta0: jax.Array  # contact position (measured reading), API units from the start pose
    theta0_true: jax.Array
    force_end: jax.Array  # reach: settled true force [N]
    dtheta_end: jax.Array  # reach: settled Δθ
    delta_end: jax.Array  # reach: object deformation when settled [mm]
    status: jax.Array
    steps: jax.Array


class StepOut(NamedTuple):
    """What one physics step reports (all scalars, API units)."""

    theta: jax.Array  # displacement at the start of the step (API units)
    force: jax.Array  # true contact force measured during the step [N]
    delta: jax.Array  # object deformation at the start of the step [mm]


class Acquisition(NamedTuple):
    """Everything one press of each object gives (see :func:`acquire`).

    Attributes:
      curves_dF, curves_dtheta: ``[n, points]`` the learning curve (Fig. 2).
      samples_dF, samples_dtheta: ``[n, n_samples]`` position-control samples
        (Eq. 1) when a policy was given, else force-control samples at
        ``levels``.
      truth_dtheta: ``[n]`` Δθ at which the true force reaches ``target_force``.
      reachable: ``[n]`` bool, the press finished (all of the above valid).
      status: ``[n]`` :class:`stiffjax.Status` bits (``stiffjax.describe_status``).
      steps: ``[n]`` physics steps the object needed.
    """

    curves_dF: np.ndarray
    curves_dtheta: np.ndarray
    samples_dF: np.ndarray
    samples_dtheta: np.ndarray
    truth_dtheta: np.ndarray
    reachable: np.ndarray
    status: np.ndarray
    steps: np.ndarray
