"""sims.force_channel: the fingertip's force lever identified by settles on MJX, against the
finger's geometry (100 cos θ mm); tests/sims/conftest.py's `grasp_setup` identifies it."""

import numpy as np

from sims import force_channel as FCH


def test_force_channel_identified_is_the_geometric_lever(grasp_setup):
    ch = grasp_setup["channel"]
    assert abs(ch.c0 - 100.0) < 0.5 and ch.residual < 0.5
    th = np.linspace(0.0, 0.2, 5)
    np.testing.assert_allclose(FCH.lever(ch, th), 100 * np.cos(th), rtol=5e-3)
