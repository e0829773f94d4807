"""The joint displacement generator (stiffjax.displacement, Eqs. 5-6): Eq. 6 by hand and as Eq. 3's
inverse; the paper generator's fallback where Eq. 6 has no real root; the monotone generator on an
object stiffer than the map, against the paper generator's falling Δθ_T."""

import jax
import numpy as np
import pytest

import stiffjax as sj

from . import training


@pytest.fixture(scope="module")
def tmap():
    return training.training_map()


def test_invert_error_hand_cases():
    # Eq. 6 by hand: err=3, Z=4 -> sqrt(9+16)=5 ; err=-3, Z=5 -> sqrt(25-9)=4
    np.testing.assert_allclose(sj.invert_error(3.0, 4.0), 5.0, rtol=1e-6)
    np.testing.assert_allclose(sj.invert_error(-3.0, 5.0), 4.0, rtol=1e-6)
    # err_T more negative than Z allows: clipped at 0, not NaN
    assert float(sj.invert_error(-6.0, 5.0)) == 0.0


def test_eq6_inverts_eq3_exactly():
    k1, k2 = jax.random.split(jax.random.PRNGKey(3))
    dt = jax.random.uniform(k1, (1000,), minval=0.0, maxval=20.0)
    z = jax.random.uniform(k2, (1000,), minval=0.0, maxval=20.0)
    back = np.asarray(sj.invert_error(sj.signed_error(dt, z), z), np.float64)
    dt, z = np.asarray(dt, np.float64), np.asarray(z, np.float64)
    # exact up to float32 rounding of Δθ² - Z² + Z² (a few ulps of max(Δθ², Z²))
    assert np.all(np.abs(back**2 - dt**2) <= 4 * np.finfo(np.float32).eps * np.maximum(dt**2, z**2))
    np.testing.assert_allclose(back[dt > 0.5 * z], dt[dt > 0.5 * z], rtol=1e-5)


STIFFENING = (np.array([1.0, 4.0, 5.0]), np.array([0.2, 0.25, 0.26]))  # far stiffer than column 0


def test_paper_eq6_without_real_root_falls_back_and_flags(tmap):
    # falling err: err_T < -Z_T at a high target, so Eq. 6 has no real root
    e = sj.estimate(tmap, *STIFFENING, 9.9, 1e9, generator="paper")
    assert int(e.status) & sj.Status.EQ6_CLIPPED
    assert float(e.dtheta) == pytest.approx(float(e.z_target)) and float(e.dtheta) > 0


def test_stiffening_object_is_monotone_bracketed_and_unflagged(tmap):
    # the paper path on these samples: 0.317 at 3 N, 0.300 at 4 N, 0.205 at 5 N, 0.049 at 5.5 N,
    # then a jump to the column's Z_T with EQ6_CLIPPED: the monotone generator has none of it
    targets = np.array([0.5, 1.0, 3.0, 4.0, 5.0, 5.5, 5.6, 7.0, 9.9])
    d = np.array([float(sj.estimate(tmap, *STIFFENING, t, 1e9).dtheta) for t in targets])
    paper = np.array(
        [float(sj.estimate(tmap, *STIFFENING, t, 1e9, generator="paper").dtheta) for t in targets]
    )
    assert np.any(np.diff(paper) < 0)  # the failure this generator removes
    assert np.all(np.diff(d) >= 0)
    np.testing.assert_allclose(d[[1, 3, 4]], STIFFENING[1], rtol=1e-6)  # through the samples
    assert 0.2 < d[2] < 0.25 and d[5] >= 0.26 and d[0] < 0.2
    assert d[-1] < 0.35  # a stiffening object stays stiff beyond its last sample
