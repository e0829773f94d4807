"""What the tests of tests/sims share besides their fixtures (tests/sims/conftest.py): the call
shape, the targets, the law objects and their reference curves, the pin beds' helpers."""

import contextlib
import importlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sims import checks, program
from stiffjax import laws
from stiffjax.laws import Objects, displacement

acquisition = importlib.import_module("sims.acquire")  # (sims.acquire is also a function)

N = 6  # objects per compiled call, every platform (physics: chunk N, sims.load's CPU chunk)
FC = 0.05  # the law platforms' contact force F_0
TIP = 0.1  # finger: fingertip distance from the hinge [m]
TARGET = 5.0  # the pin beds' ground-truth force ΔF_T [N]
F_T = 5.0  # the grasps' target force [N]
GRID = (3, 3)  # the pin beds of the physics programs, every platform: 9 pins
NG = 3  # gripper pin beds: foam, layered, viscoelastic
K_P = 0.3  # the pin-bed grasps' co-contraction
TOP = 6.0  # the pin-bed maps' force range [N]: 16 rows, so a held press makes ~16 stops


def law_objects():
    """Two of each family, one stiff (2.5 mm at 10 N) and one soft (10 mm at 10 N)."""
    fam = np.array([0, 0, 1, 1, 2, 2], np.int32)
    dref = np.array([2.5, 10.0, 2.5, 10.0, 2.5, 10.0])
    n_pow, curv = np.array([2.2, 1.4]), np.array([3.0, 1.5])
    p1 = np.r_[10 / dref[:2] ** n_pow, 10 / np.expm1(curv), 10 / dref[4:]]
    p2 = np.r_[n_pow, curv / dref[2:4], 1.0, 1.0]
    return Objects(jnp.asarray(fam), jnp.asarray(p1, jnp.float32), jnp.asarray(p2, jnp.float32))


def object_dtheta(plat, objs, dF):
    """Independent reference: Δθ from first contact that deforms each object to F_0 + ΔF."""
    d1 = np.asarray(
        displacement(jax.tree_util.tree_map(lambda x: x[:, None], objs), FC + np.asarray(dF))
    )
    d0 = np.asarray(displacement(objs, FC))[:, None]
    if plat.name == "gripper":
        return d1 - d0  # closing = object deformation (mm)
    # the tip goes down by TIP sin(theta); deformation in mm
    return np.degrees(np.arcsin(d1 / 1e3 / TIP) - np.arcsin(d0 / 1e3 / TIP))


def take(objs, idx):
    """The objects ``idx`` (an index array or slice) of a batch."""
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[idx], objs)


def with_fields(objs, **fields):
    """Pin beds with some fields replaced (float32)."""
    return objs._replace(**{k: np.asarray(v, np.float32) for k, v in fields.items()})


@contextlib.contextmanager
def laws_refused():
    """Every object law of stiffjax.laws (and the names sims imported from it) raising; the
    calls made are listed in the yielded list."""
    calls = []

    def refuse(*args, **kwargs):
        calls.append(args)
        raise AssertionError("stiffjax.laws was called on the physics object path")

    mp = pytest.MonkeyPatch()
    for name in (
        "force",
        "displacement",
        "sample_objects",
        "training_objects",
        "learning_curves",
        "force_samples",
        "position_samples",
        "ground_truth",
    ):
        mp.setattr(laws, name, refuse)
    mp.setattr(program, "displacement", refuse)
    mp.setattr(checks, "displacement", refuse)
    try:
        yield calls
    finally:
        mp.undo()
