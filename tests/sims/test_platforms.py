"""sims.platforms: the two MJX platforms' models (the law objects' settled force, the press
speeds) and their constants' checks.  The presses run the law platforms' programs of
tests/sims/conftest.py (N objects a call)."""

import jax
import numpy as np
import pytest

import sims
from sims import program
from stiffjax.laws import displacement, force
from stiffjax.sensor import IDEAL

from .support import FC, TIP


def test_steady_state_force_matches_law(law_plat, law_objs, law_curves):
    """Settled sensor force (noise off) = the law at the measured object deformation, within 1 %."""
    cdF, cdt = law_curves
    for k in (3, 15, 31):  # ΔF about 1, 5 and 10 N on every object
        jobs = program.make_jobs(
            law_objs, jax.random.PRNGKey(0), mode=program.REACH, target=cdt[:, k]
        )
        res = program.run(law_plat, jobs, program.make_shared(None, IDEAL, FC))
        assert np.all(np.asarray(res.status) == 0)
        f_sensor = np.asarray(res.force_end) + FC
        f_law = np.asarray(force(law_objs, res.delta_end))
        np.testing.assert_allclose(f_sensor, f_law, rtol=0.01)
        assert np.all(f_law > 0.5)


def test_press_speed_scales_with_compliance_and_evens_out_press_lengths(law_plat, law_objs):
    """Stiff objects press at press_speed, soft ones proportionally faster
    (their compliance at speed_force), so no press is much longer than one
    of a speed_travel-soft object; the law-match tests above run on both."""
    v = np.asarray(sims.platforms.press_speeds(law_plat, law_objs))
    travel = np.asarray(displacement(law_objs, law_plat.speed_force))
    ratio = np.clip(
        travel / law_plat.speed_travel, 1.0, law_plat.press_speed_max / law_plat.press_speed
    )
    np.testing.assert_allclose(v, law_plat.press_speed * ratio, rtol=1e-6)
    assert np.all(v[0::2] == law_plat.press_speed) and np.all(v[1::2] > 1.5 * law_plat.press_speed)
    res = program.run(
        law_plat,
        program.make_jobs(law_objs, jax.random.PRNGKey(0), levels=[10.0]),
        program.make_shared(None, IDEAL, FC),
    )
    assert np.all(np.asarray(res.status) == 0)
    # steps to 10 N: about speed_travel at press_speed for the soft ones (plus contact), fewer for
    # stiff ones
    v_mm = (
        law_plat.press_speed
        if law_plat.name == "gripper"
        else np.radians(law_plat.press_speed) * TIP * 1e3
    )  # mm/s
    at_base = law_plat.speed_travel / (v_mm * law_plat.dt)
    assert np.all(np.asarray(res.steps) < 1.3 * at_base), (res.steps, at_base)


def test_unknown_platforms_and_settings_are_refused():
    with pytest.raises(ValueError, match="unknown platform"):
        sims.load("hand")
    with pytest.raises(ValueError, match="odd integers"):
        sims.load("finger", objects="physics", grid=(2, 2))
    with pytest.raises(ValueError, match="objects must be"):
        sims.load("finger", objects="jelly")


def test_mjx_implementation_choices_are_checked_before_anything_loads():
    """sims.impl: an unknown impl, Warp on the chunked schedule and an impl for law objects are
    refused by name; without warp-lang, impl="warp" says how to install it."""
    with pytest.raises(ValueError, match="impl must be one of"):
        sims.load("finger", objects="physics", impl="cuda")
    with pytest.raises(ValueError, match="pool schedule only"):
        sims.load("finger", objects="physics", impl="warp", schedule="chunks")
    with pytest.raises(ValueError, match="unknown platform setting"):
        sims.load("finger", impl="warp")
    try:
        import warp  # noqa: F401
    except ImportError:
        with pytest.raises(ValueError, match="pip install warp-lang"):
            sims.load("finger", objects="physics", impl="warp")
