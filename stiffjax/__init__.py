"""stiffjax: tactile stiffness estimation with a topographic-map neural estimator, in JAX.

Architecture of "A Neural Tactile Architecture Applied to Real-time Stiffness
Estimation for a Large Scale of Robotic Grasping Systems":

* displacement neural estimator: :mod:`stiffjax.topomap` (the map),
  :mod:`stiffjax.sampling` (Eqs. 1-2), :mod:`stiffjax.polynomial` (Eqs. 1, 5),
  :mod:`stiffjax.estimator` (Eqs. 3-4 and the entry points),
  :mod:`stiffjax.displacement` (the joint displacement generator, Eqs. 5-6),
  :mod:`stiffjax.fused` (the same estimate as one Pallas GPU kernel for huge
  batches), :mod:`stiffjax.stream` (actuation phase over many objects),
  :mod:`stiffjax.realtime` (one object per control-loop tick);
* status bits shared by every result: :mod:`stiffjax.status`;
* reference object laws and the analytic platform: :mod:`stiffjax.laws`,
  :mod:`stiffjax.sensor`.

Every function is pure and un-jitted: compose ``jax.jit``/``jax.vmap`` as you
need.  Importing stiffjax needs JAX and NumPy only (no MuJoCo).
"""

from . import (
    baselines,
    displacement,
    go,
    grasp_metrics,
    grasp_options,
    joint,
    laws,
    pipeline,
    sensor,
    status,
    tune,
    vam,
)
from .baselines import (
    exponential_fit,
    hunt_crossley_fit,
    linear_fit,
    nearest_curve,
    power_law_fit,
    rls_fit,
)
from .displacement import GENERATORS, monotone_displacement, paper_displacement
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
from .grasp_options import GraspOptions
from .io import load_map, load_map_labels, save_map
from .joint import JointParams
from .pipeline import GraspOut, grasp, learn_vam, plan_tensions
from .polynomial import polyfit, polyval
from .realtime import RealtimeEstimator, RealtimeResult
from .sampling import fit_position_policy, force_levels, next_step, sample_position
from .sensor import SensorModel, check_sensor, read_force
from .status import Status, describe_status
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
    Estimate,
    PositionPolicy,
    Stream,
    StreamOut,
    TopoMap,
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
    "GENERATORS",
    "GraspOptions",
    "GraspOut",
    "JointParams",
    "PositionPolicy",
    "RealtimeEstimator",
    "RealtimeResult",
    "SensorModel",
    "Status",
    "StiffjaxInputError",
    "Stream",
    "StreamOut",
    "TopoMap",
    "VAM",
    "add_curve",
    "baselines",
    "check_curves",
    "check_sensor",
    "compact_map",
    "describe_status",
    "displacement",
    "erg_sample",
    "erg_tensions",
    "estimate",
    "estimate_batch",
    "estimate_fused",
    "estimate_unchecked",
    "exponential_fit",
    "fit_position_policy",
    "force_levels",
    "go",
    "go_progress",
    "go_signal",
    "go_trajectory",
    "grasp",
    "grasp_metrics",
    "grasp_options",
    "hunt_crossley_fit",
    "invert_error",
    "joint",
    "laws",
    "learn_map",
    "learn_vam",
    "linear_fit",
    "load_map",
    "load_map_labels",
    "monotone_displacement",
    "nearest_curve",
    "next_step",
    "paper_displacement",
    "pipeline",
    "plan_tensions",
    "polyfit",
    "polyval",
    "power_law_fit",
    "read_cell",
    "read_force",
    "read_rows",
    "resample_curve",
    "rls_fit",
    "run_stream",
    "sample_position",
    "save_map",
    "sensor",
    "signed_error",
    "status",
    "stream_columns",
    "tune",
    "umbral_unit",
    "vam",
    "vam_adapt",
    "vam_apply",
    "vam_fit",
    "vam_loss",
    "vam_optax",
    "vam_residual",
    "vam_step",
    "vam_step_optax",
]
