"""What an acquisition refuses before it presses: the platform, the objects, the force range,
the sensing mode; and how the objects a press could not finish are reported."""

from __future__ import annotations

import warnings

import jax
import numpy as np

from stiffjax.laws import Objects, displacement
from stiffjax.sensor import SensorModel
from stiffjax.status import describe_status

from . import physical as PH
from . import program
from .objects import check_objects, fail, stiffness
from .platforms import Platform


def _check_platform(plat):
    if not isinstance(plat, Platform):
        fail(
            f"expected a platform from sims.load('gripper' | 'finger'), got {type(plat).__name__}."
        )


def _check_objects_for(plat: Platform, objs) -> int:
    """The batch size of ``objs``, which must be of the platform's object source."""
    if plat.physics:
        if not PH.is_physics(objs):
            fail(
                f"this {plat.name} presses physics objects (sims.load(..., objects='physics')): "
                "draw them with sims.make_objects(key, n, families=('foam', 'layered', "
                "'viscoelastic')), or load the law platform for law objects."
            )
        return PH.check_beds(objs, grid=plat.grid)
    if PH.is_physics(objs):
        fail(
            f"physics objects need the pin-bed platform: sims.load({plat.name!r}, "
            "objects='physics')."
        )
    return check_objects(objs)


def _check_force_top(plat: Platform, top, sensor: SensorModel, what: str):
    top = float(top)
    if not np.isfinite(top) or top <= 0:
        fail(f"{what} must be a finite force increment > 0 N, got {top!r}.")
    absolute = top + plat.contact_force
    if absolute > sensor.saturation:
        fail(
            f"{what} = {top:g} N (absolute {absolute:g} N with F_0 = {plat.contact_force:g} N) is "
            "above the "
            f"sensor's saturation {sensor.saturation:g} N: the sensor could never read it. Lower "
            f"{what} or "
            "use a sensor with a larger range."
        )
    if absolute > plat.force_limit:
        fail(
            f"{what} = {top:g} N is above what the {plat.name}'s actuators can hold "
            f"({plat.force_limit:g} N): lower it."
        )


@jax.jit
def _stiffness_at_force(objs: Objects, force):
    # one compiled program per batch shape instead of a dozen eager ops
    return stiffness(objs, displacement(objs, force))


def _check_stiffness(plat: Platform, objs: Objects, top):
    """Reject objects too stiff for the timestep at the top of their press.

    Law objects only: a physics object's springs are bounded where it is
    made (:func:`sims.physical.check_beds`), and it has no law to ask."""
    if plat.physics:
        return
    force = np.asarray(top, np.float32) + np.float32(plat.contact_force)
    n = int(np.shape(objs.family)[0])
    # padded (copies of the last object) to the bucketed size: one compile serves every request
    take = np.minimum(np.arange(program.bucket(n)), n - 1)
    force = np.broadcast_to(force, (n,))[
        take
    ]  # a scalar top or one per object: one shape either way
    k = np.asarray(_stiffness_at_force(Objects(*(np.asarray(x)[take] for x in objs)), force))[:n]
    bad = np.flatnonzero(~(k <= plat.k_stable))
    if bad.size:
        i = int(bad[0])
        fail(
            f"object {i} is too stiff for the {plat.name} at {float(top):g} N: dF/dδ = {k[i]:.3g} "
            "N/mm > "
            f"{plat.k_stable:g} N/mm, the largest the {plat.dt * 1e3:g} ms timestep integrates "
            "stably "
            f"({bad.size} such objects). Use softer objects or a lower force."
        )


def _key(key):
    return jax.random.PRNGKey(0) if key is None else key


def _unreachable(res: program.PressResult, what: str, on_unreachable: str):
    """The objects a press could not finish: raised (``"raise"``), or NaN rows with a
    warning that counts them (``"nan"``, the default: flagged, never a made-up number)."""
    bad = np.flatnonzero(np.asarray(res.status) != 0)
    if bad.size:
        i = int(bad[0])
        why = describe_status(np.asarray(res.status)[i])
        text = (
            f"{bad.size} of {np.size(res.status)} object(s) could not finish the {what}, e.g. "
            f"object {i}: {why} (objects {bad[:8].tolist()}...). Too soft for the platform's "
            "stroke or too stiff for its force limit"
        )
        if on_unreachable == "raise":
            fail(f"{text}: drop them, lower the force, or pass on_unreachable='nan' for NaN rows.")
        warnings.warn(f"{text}: their rows are NaN.", stacklevel=3)
    return bad


def _check_choice(name, value, choices):
    if value not in choices:
        fail(f"{name} must be one of {choices}, got {value!r}.")


SENSING = tuple(program.SENSING)  # "moving", "held"


def _sensing(plat: Platform, sensing) -> int:
    """The program's code of ``sensing`` (``"held"`` only on a physics platform)."""
    _check_choice("sensing", sensing, SENSING)
    if sensing == "held" and not plat.physics:
        fail(
            "sensing='held' reads settled presses of physics objects: load the platform with "
            "sims.load(name, objects='physics'), or use sensing='moving'."
        )
    return program.SENSING[sensing]
