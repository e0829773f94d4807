"""sims: the paper's two robotic platforms simulated on MuJoCo MJX.

``import sims`` needs mujoco + mujoco-mjx (3.17.0); ``import stiffjax`` never
does.  A typical sweep::

    import jax, sims, stiffjax as sj
    plat = sims.load("gripper")                      # or "finger"
    train = sims.make_objects(jax.random.PRNGKey(0), 8)
    cdF, cdt = sims.learning_curves(plat, train, max_force=10.0, points=32)
    tmap = sj.learn_map(cdF, cdt)
    policy = sj.fit_position_policy(cdF, cdt, n=3)
    objs = sims.make_objects(jax.random.PRNGKey(1), 4096)
    sdF, sdt = sims.acquire_samples(plat, objs, mode="position", n=3, policy=policy)
    truth, ok = sims.ground_truth(plat, objs, target_force=5.0)
    reached = sims.reach(plat, objs, truth)          # ΔF at a displacement

Physics objects (pin beds whose stiffness comes from MuJoCo's contact
solver, :mod:`sims.physical`) go through the same calls on the pin-bed
platform::

    plat = sims.load("gripper", objects="physics")
    objs = sims.make_objects(key, 4096, families=("foam", "layered", "viscoelastic"))

Units: ΔF in N above the first-contact force F_0 (``plat.contact_force``);
Δθ from first contact in mm of gripper closing or degrees of finger angle.
See :mod:`sims.platforms` (models, numerics), :mod:`sims.types` (the press's
types), :mod:`sims.program` (the one compiled press program, batch by batch),
:mod:`sims.press` (one object's press, step by step), :mod:`sims.scene` (the
pin-bed scene), :mod:`sims.acquire` (this API) and :mod:`sims.finger`
(tension-driven finger for the joint controller).
"""

from stiffjax.status import Status, describe_status

from . import physical, scene, types
from .acquire import (
    DEFAULT_SENSOR,
    Acquisition,
    acquire,
    acquire_samples,
    ground_truth,
    learning_curves,
    reach,
    to_stream,
)
from .finger import FingerObs, finger_closed_loop, finger_init, finger_rollout, finger_step
from .force_channel import identify_force_channel
from .grasp import grasp_mjx
from .objects import ALL_FAMILIES, check_objects, make_objects, object_source, stiffness
from .platforms import PLATFORMS, Platform, finger_tensions, load, physics_step
from .scene import object_model
from .types import PhysicsObjects
from .vam_learning import adapt_vam_mjx, learn_vam_mjx

__all__ = [
    "ALL_FAMILIES",
    "Acquisition",
    "DEFAULT_SENSOR",
    "FingerObs",
    "PLATFORMS",
    "PhysicsObjects",
    "Platform",
    "Status",
    "acquire",
    "acquire_samples",
    "adapt_vam_mjx",
    "check_objects",
    "describe_status",
    "finger_closed_loop",
    "finger_init",
    "finger_rollout",
    "finger_step",
    "finger_tensions",
    "grasp_mjx",
    "ground_truth",
    "identify_force_channel",
    "learn_vam_mjx",
    "learning_curves",
    "load",
    "make_objects",
    "object_model",
    "object_source",
    "physical",
    "physics_step",
    "reach",
    "scene",
    "stiffness",
    "to_stream",
    "types",
]
