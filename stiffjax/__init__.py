"""stiffjax: tactile stiffness estimation with a topographic-map neural estimator, in JAX.

Architecture of "A Neural Tactile Architecture Applied to Real-time Stiffness
Estimation for a Large Scale of Robotic Grasping Systems":

* displacement neural estimator: :mod:`stiffjax.topomap` (the map),
  :mod:`stiffjax.sampling` (Eqs. 1-2), :mod:`stiffjax.polynomial` (Eqs. 1, 5),
  :mod:`stiffjax.estimator` (Eqs. 3-6), :mod:`stiffjax.fused` (the same
  estimate as one Pallas GPU kernel for huge batches), :mod:`stiffjax.stream`
  (actuation phase over many objects);
* reference object laws and the analytic platform: :mod:`stiffjax.laws`,
  :mod:`stiffjax.sensor`.

Every function is pure and un-jitted: compose ``jax.jit``/``jax.vmap`` as you
need.  Importing stiffjax needs JAX and NumPy only (no MuJoCo).
"""

from . import baselines, go, joint, laws, pipeline, sensor, tune, vam
from .baselines import (
    exponential_fit,
    hunt_crossley_fit,
    linear_fit,
    nearest_curve,
    power_law_fit,
    rls_fit,
)
from .estimator import (
    estimate,
    estimate_batch,
    estimate_unchecked,
    invert_error,
    signed_error,
    umbral_unit,
)
from .fused import estimate_fused
from .go import go_progress, go_signal, go_trajectory
from .io import load_map, save_map
from .joint import JointParams
from .pipeline import GraspOut, grasp, learn_vam, plan_tensions
from .polynomial import polyfit, polyval
from .realtime import RealtimeEstimator, RealtimeResult
from .sampling import fit_position_policy, force_levels, next_step, sample_position
from .sensor import SensorModel, check_sensor, read_force
from .stream import run_stream, stream_columns
from .topomap import (
    add_curve,
    check_curves,
    compact_map,
    learn_map,
    read_cell,
    read_rows,
    resample_curve,
)
from .types import (
    STATUS_CAPACITY_FULL,
    STATUS_DEGENERATE,
    STATUS_EQ6_CLIPPED,
    STATUS_K_RANGE,
    STATUS_NONFINITE,
    STATUS_NOT_SETTLED,
    STATUS_OK,
    STATUS_SAMPLE_EXTRAPOLATED,
    STATUS_TARGET_EXTRAPOLATED,
    STATUS_UNREACHABLE,
    STATUS_VAM_UNSTABLE,
    Estimate,
    PositionPolicy,
    Stream,
    StreamOut,
    TopoMap,
    describe_status,
)
from .validate import StiffjaxInputError
from .vam import (
    VAM,
    erg_sample,
    erg_tensions,
    vam_adapt,
    vam_apply,
    vam_fit,
    vam_loss,
    vam_optax,
    vam_residual,
    vam_step,
    vam_step_optax,
)

__version__ = "0.1.0"

__all__ = [
    "Estimate",
    "PositionPolicy",
    "RealtimeEstimator",
    "RealtimeResult",
    "SensorModel",
    "Stream",
    "StreamOut",
    "TopoMap",
    "StiffjaxInputError",
    "STATUS_OK",
    "STATUS_TARGET_EXTRAPOLATED",
    "STATUS_SAMPLE_EXTRAPOLATED",
    "STATUS_NONFINITE",
    "STATUS_CAPACITY_FULL",
    "STATUS_DEGENERATE",
    "STATUS_EQ6_CLIPPED",
    "baselines",
    "exponential_fit",
    "hunt_crossley_fit",
    "linear_fit",
    "nearest_curve",
    "power_law_fit",
    "rls_fit",
    "STATUS_UNREACHABLE",
    "STATUS_K_RANGE",
    "STATUS_VAM_UNSTABLE",
    "STATUS_NOT_SETTLED",
    "VAM",
    "GraspOut",
    "JointParams",
    "erg_sample",
    "erg_tensions",
    "go",
    "go_progress",
    "go_signal",
    "go_trajectory",
    "grasp",
    "joint",
    "tune",
    "learn_vam",
    "pipeline",
    "plan_tensions",
    "vam",
    "vam_adapt",
    "vam_apply",
    "vam_fit",
    "vam_loss",
    "vam_optax",
    "vam_residual",
    "vam_step",
    "vam_step_optax",
    "add_curve",
    "compact_map",
    "describe_status",
    "estimate",
    "estimate_batch",
    "estimate_fused",
    "estimate_unchecked",
    "check_curves",
    "fit_position_policy",
    "force_levels",
    "invert_error",
    "laws",
    "learn_map",
    "load_map",
    "check_sensor",
    "next_step",
    "polyfit",
    "polyval",
    "read_cell",
    "read_force",
    "read_rows",
    "resample_curve",
    "run_stream",
    "sample_position",
    "save_map",
    "sensor",
    "signed_error",
    "stream_columns",
    "umbral_unit",
]
