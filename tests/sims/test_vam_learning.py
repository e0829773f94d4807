"""sims.vam_learning: the VAM learned from ERG settles on the MJX finger against the analytic
inverse of the muscle model, and adapted online by Eq. 7 to a load it never saw."""

import numpy as np
import pytest

import sims
from sims import vam_learning as VL
from stiffjax.validate import StiffjaxInputError

from .support import F_T, N


def test_vam_learned_on_mjx_is_the_muscle_inverse(grasp_setup):
    # A1 = K + θ/(2 θ_s), A2 = K - θ/(2 θ_s): W = [[1, 1/3, 0], [1, -1/3, 0]].
    W = np.asarray(grasp_setup["vam"].W)
    ref = np.array([[1.0, 1 / 3, 0.0], [1.0, -1 / 3, 0.0]])
    np.testing.assert_allclose(W, ref, atol=2e-3)
    assert grasp_setup["used"] >= 10 and np.all(grasp_setup["res"] < 1e-3)


def test_online_eq7_learns_an_external_load(grasp_setup):
    """A 100 N·mm load the VAM never saw costs ~10 % of F_T; Eq. 7 on one round of grasps' own (θ,
    F) readings brings the next round back within the no-load tolerance (prototype: 10-17 % -> < 1
    %)."""
    s = grasp_setup
    args = (s["plat"], s["tmap"])
    kw = dict(channel=s["channel"], batch=N, load=100.0)
    first = sims.grasp_mjx(*args, s["vam"], s["objs"], F_T, 0.2, **kw)
    assert np.all(first.status == 0) and np.min(first.rel_error) > 0.05
    vam, used = VL.adapt_vam_mjx(s["plat"], s["vam"], first, channel=s["channel"])
    assert used == N and int(vam.status) == 0
    second = sims.grasp_mjx(*args, vam, s["objs"], F_T, 0.2, **kw)
    assert np.all(second.status == 0) and np.max(second.rel_error) < 0.03
    # the pairs are the ones the grasps produced: adapting on settled no-load grasps barely moves W
    again, _ = VL.adapt_vam_mjx(s["plat"], s["vam"], s["out"][0.2], channel=s["channel"])
    assert np.max(np.abs(np.asarray(again.W) - np.asarray(s["vam"].W))) < 0.2 * np.max(
        np.abs(np.asarray(vam.W) - np.asarray(s["vam"].W))
    )
    with pytest.raises(StiffjaxInputError, match="diverges"):
        VL.adapt_vam_mjx(s["plat"], s["vam"], first, channel=s["channel"], lr=5.0)
