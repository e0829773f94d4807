"""The paper's closed loop on the MJX finger: estimator -> VAM -> GO -> opponent muscles (Sections
3.2-3.3).

:func:`grasp_mjx` takes a target force F_T and a co-contraction K and, for a
batch of unknown objects:

1. samples each object on the MJX finger by force control (one press per
   object through :mod:`sims.program`, the same program as
   :func:`sims.acquire_samples`; it also gives the measured first-contact
   angle θ_0);
2. estimates Δθ_T with the topographic map (Eqs. 3-6);
3. turns ``(K, θ_c)`` into target tensions ``(A1, A2)`` in [0, 1] with the
   VAM, where θ_c is the virtual angle of the force channel (below);
4. shapes the move from the rest tensions ``VAM(K, 0)`` to the target with
   the GO signal (:func:`stiffjax.go.go_progress`);
5. every 1 ms step, turns the tensions into a joint torque with the
   opponent-muscle model (:func:`stiffjax.joint.joint_torque`: position from
   ``A1 - A2``, stiffness from ``A1 + A2``) and drives the MJX finger's two
   tendon actuators with it (:func:`sims.finger_tensions`), through
   :func:`sims.finger_closed_loop`;

and returns the reached force, the A1, A2, θ, F trajectories, the error
``|ΔF - F_T| / F_T``, overshoot and settling time (:class:`stiffjax.grasp_metrics.GraspOut`).

Muscle model on MJX.  The MJX finger has no stiffness of its own (its
tendons are pure motors, torque ``0.01 m (T1 - T2)``), so the FLETE muscle
pair is computed in JAX and applied as that net torque:
``τ = κ(S) (θ_c(A) - θ) - b(S) ω`` with ``κ = k0 + k1 (A1 + A2)`` [N·mm/rad],
``θ_c = θ_s (A1 - A2)``, ``b = b0 + b1 (A1 + A2)``; parameters
:data:`MJX_PARAMS` (k0 = 4000, k1 = 20000 N·mm/rad: κ = 12 N·m/rad at the
paper's K = 0.2, a 1.2 N/mm fingertip at the 100 mm lever; θ_s = 1.5 rad;
b0 = 200, b1 = 500 N·mm·s/rad on top of the model's 0.75 N·m·s/rad joint
damping).  The muscle viscosity is explicit (the controller sees the state
one step late and predicts θ one step ahead), stable for b·dt/I < 1, i.e.
b < 2 N·m·s/rad here.  The MJX tendon tensions are
``T = K_N + max(±τ, 0) / r`` (``K_N = plat.co_contraction``, 2 N): they
carry the torque, the stiffness lives in the muscle law.

VAM.  Learned on MJX (:func:`learn_vam_mjx`): the ERG draws random tension
pairs, each held constant on the MJX finger pressing a null object
(1 µN/mm, the plate moves freely) until it settles; least squares on
``(K, θ_settled [rad]) -> (A1, A2)`` (``stiffjax.vam_fit``).  Adapted online
by Eq. 7 from the grasps it commands (:func:`adapt_vam_mjx`): each settled
grasp gives the pair (K, the angle its tensions would have held without the
object) -> its tensions, so an unmodelled load is learned within a round of
grasps.

Force channel.  At rest the muscle torque balances the contact:
``κ(K) (θ_c - θ) = L_eff(θ) F`` [L_eff in mm].  The effective lever of the
fingertip force is identified on MJX by settles against linear objects
(:func:`identify_force_channel`, least squares ``L_eff = c0 + c2 θ²``;
geometry predicts ``100 cos θ`` mm: the contact normal stays vertical and
passes through the tip sphere's centre).  The joint then aims at
``θ_c = θ_T + L_eff(θ_T) (F_T + F_0) / κ(K)`` with ``θ_T = θ_0 + Δθ_T``
(:func:`virtual_angle`): a compliant joint holds a force by aiming past the
surface.  So the reached force is exact when Δθ_T is; an error of Δθ_T is
shared between joint and object springs, and shows up less at small K.

External load.  ``load`` [N·mm] is a torque opposing flexion added to the
joint from ``load_onset`` on (unmodelled by the controller).  The joint
settles where ``κ (θ_c - θ) - τ_ext = L_eff(θ) F(δ(θ))``, δ = 100 sin θ mm
(:func:`predicted_force`): the force drops by about
``τ_ext / L_eff · k_o / (k_o + κ/L_eff²)`` (k_o the object's tip
stiffness), less for larger K (a stiffer joint).

Units: Δθ in degrees (the finger's API unit) outside, joint angles in rad
inside the muscle model, forces in N above the contact force F_0 = 0.05 N
(``ΔF``), torques in N·mm, time in s.
"""

from stiffjax.grasp_metrics import summarize

from .finger_control import (
    MJX_PARAMS,
    STEPS,
    TAIL,
    TIP_MM,
    LoopState,
    controller,
    free_objects,
    linear_objects,
    loop_state,
    run_chunks,
    settle,
)
from .force_channel import (
    GEOMETRIC_CHANNEL,
    ForceChannel,
    identify_force_channel,
    lever,
    predicted_force,
    virtual_angle,
)
from .grasp import grasp_mjx
from .vam_learning import adapt_vam_mjx, erg_tensions_mjx, learn_vam_mjx

__all__ = [
    "GEOMETRIC_CHANNEL",
    "MJX_PARAMS",
    "STEPS",
    "TAIL",
    "TIP_MM",
    "ForceChannel",
    "LoopState",
    "adapt_vam_mjx",
    "controller",
    "erg_tensions_mjx",
    "free_objects",
    "grasp_mjx",
    "identify_force_channel",
    "learn_vam_mjx",
    "lever",
    "linear_objects",
    "loop_state",
    "predicted_force",
    "run_chunks",
    "settle",
    "summarize",
    "virtual_angle",
]
