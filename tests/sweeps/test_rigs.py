"""A sweep's platform (sweeps.rigs) on the analytic laws: the ground truth and the force reached at
a displacement, against the laws written out in NumPy, at any leading axes of the displacements;
no MJX program to fix or compile; the platform and sensing options refused with a fix."""

import warnings

import numpy as np
import pytest

from stiffjax import laws
from sweeps import rigs


def _force(objs, delta):
    """The laws' forces, in NumPy: p1 δ^p2 (power), p1 (exp(p2 δ) - 1) (exponential)."""
    fam, p1, p2 = (np.asarray(a, np.float64) for a in (objs.family, objs.p1, objs.p2))
    expo = fam == laws.EXPONENTIAL
    return np.where(expo, p1 * np.expm1(np.where(expo, p2, 0.0) * delta), p1 * delta**p2)


def test_analytic_rig_reaches_the_laws_truth_at_any_leading_axes():
    rig = rigs.load_rig("analytic")
    assert (rig.name, rig.units, rig.physics) == ("analytic", "mm", False)
    assert rig.one_program() is rig and rig.start_compile() is None
    objs = laws.training_objects(4)  # power and exponential in turn
    targets = np.array([2.0, 4.0, 6.0, 8.0], np.float32)
    truth = np.asarray(rig.ground_truth(objs, targets), np.float64)
    np.testing.assert_allclose(_force(objs, truth), targets, rtol=1e-4)
    d = np.stack([truth, 0.5 * truth, 1.2 * truth]).astype(np.float32)  # [3, objects]
    reached = np.asarray(rig.reach(objs, d))
    assert reached.shape == (3, 4)
    np.testing.assert_allclose(reached, _force(objs, d.astype(np.float64)), rtol=1e-5)


@pytest.mark.parametrize(
    "name, kw, match",
    [
        ("cylinder", {}, "unknown platform 'cylinder'; choose from analytic, gripper, finger"),
        ("analytic", {"sensing": "sideways"}, "--sensing must be moving or held"),
        ("analytic", {"sensing": "held"}, "--sensing held reads settled presses"),
        ("analytic", {"impl": "warp"}, "--impl warp steps physics objects"),
        ("finger", {"impl": "torch"}, "--impl must be auto, jax or warp"),
    ],
)
def test_load_rig_refuses_unknown_platforms_and_sensing(name, kw, match):
    with pytest.raises(SystemExit, match=match):
        rigs.load_rig(name, **kw)


def test_train_engine_auto_presses_held_physics_on_c_off_the_cpu(monkeypatch):
    """--train-engine: auto is c for held physics presses on an accelerator only; c refuses
    law objects; an explicit choice stands."""
    import jax

    auto = rigs.resolve_train_engine
    assert jax.default_backend() == "cpu"
    assert auto("auto", "physics", "held") == "mjx"
    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    assert auto("auto", "physics", "held") == "c"
    assert auto("auto", "physics", "moving") == "mjx"
    assert auto("auto", "law", "moving") == "mjx"
    assert auto("auto", "physics", "held", devices="all") == "mjx"  # (a worker a process)
    assert auto("mjx", "physics", "held") == "mjx" and auto("c", "physics", "moving") == "c"
    with pytest.raises(SystemExit, match="--train-engine c presses physics objects"):
        auto("c", "law", "moving")
    with pytest.raises(SystemExit, match="--train-engine must be auto, mjx or c"):
        auto("gpu", "physics", "held")


def test_sensor_from_the_sweep_options():
    s = rigs.sensor_from(0.02, 0.005, 30.0)
    assert (s.noise_std, s.resolution, s.saturation) == (0.02, 0.005, 30.0)


def test_a_training_press_that_cannot_finish_is_named_and_left_out(monkeypatch, capsys):
    """sweeps.rigs.Rig.training_curves: a NaN row of the learning press (with the warning
    sims gives for it) is left out and named; strict stops; no row left stops."""
    from sims import physical, program
    from sims.checks import _unreachable
    from stiffjax.sensor import IDEAL

    status = np.array([0, int(program.UNFINISHED), 0])
    res = program.PressResult(*([None] * 9), status=status, steps=np.zeros(3))
    curves = (np.ones((3, 4)), np.arange(12.0).reshape(3, 4))
    curves[1][1] = np.nan

    def learning_curves(self, objs, *a, on_unreachable="raise"):
        assert on_unreachable == "nan"
        _unreachable(res, "learning press to 10 N", "nan")
        return curves

    monkeypatch.setattr(rigs.Rig, "learning_curves", learning_curves)
    rig = rigs.Rig("finger", "deg", sim=object())
    objs = physical.training_objects(3, grid=(3, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dF, dt = rig.training_curves(objs, 10.0, 4, IDEAL, None)
    np.testing.assert_array_equal(dt, curves[1][[0, 2]])
    err = capsys.readouterr().err
    assert "1 of 3 training object(s)" in err and "objects [1]" in err
    assert "step budget" in err and "the map holds 2 training curves" in err
    with pytest.raises(SystemExit, match="--strict"):
        rig.training_curves(objs, 10.0, 4, IDEAL, None, strict=True)
    curves[1][:] = np.nan
    with pytest.raises(SystemExit, match="No training curve left"):
        rig.training_curves(objs, 10.0, 4, IDEAL, None)


def test_impl_auto_steps_physics_objects_with_warp_only_on_an_accelerator(monkeypatch):
    """``--impl auto``: JAX for law objects and on a CPU; Warp for physics objects on a GPU
    where Warp is installed (the backend and the installed package stubbed)."""
    import importlib.util

    assert rigs.resolve_impl("law") == "jax"
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: object())  # Warp "installed"
    monkeypatch.setattr(rigs.jax, "default_backend", lambda: "cpu")
    assert rigs.resolve_impl("physics") == "jax"
    monkeypatch.setattr(rigs.jax, "default_backend", lambda: "gpu")
    assert rigs.resolve_impl("physics") == "warp"
    assert rigs.resolve_impl("law") == "jax"
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None)  # no Warp
    assert rigs.resolve_impl("physics") == "jax"
