"""``dtheta_std``: the standard deviation of each estimate's Δθ_T.

Against a Monte Carlo reference that never differentiates: the library's own estimate
(``stiffjax.estimator.estimate_unchecked``) of many noisy copies of the samples and of the
chosen column, each reading moved by the force noise σ through the column's slope; and, on a
robot's bags at σ = 0.02 and 0.03 N with a stiff object, the error against the objects' laws.
"""

import json

import jax
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import cli, laws
from stiffjax.estimator import estimate_unchecked

from .files import write_samples
from .test_docs import study

SIGMA = 0.02
DRAWS = 4000


def test_dtheta_std_is_the_spread_of_noisy_copies(learned, tmp_path, capsys):
    d, objs = learned
    tmap = sj.load_map(d / "map.npz")
    drawn = jax.jit(laws.sample_objects, static_argnums=1)(jax.random.PRNGKey(5), 1)
    sdF, sdt = (np.asarray(a[0], float) for a in laws.force_samples(drawn, sj.force_levels(10, 3)))
    write_samples(tmp_path / "s.csv", list(zip(sdF, sdt)))
    argv = ["estimate", str(d / "map.npz"), str(tmp_path / "s.csv"), "--force", "4.5", "--json"]
    capsys.readouterr()
    assert cli.main(argv) == 0
    assert json.loads(capsys.readouterr().out)["dtheta_std"] == 0.0  # no noise: no spread
    assert cli.main([*argv, "--noise", str(SIGMA)]) == 0
    rec = json.loads(capsys.readouterr().out)
    j = rec["column"]
    # a reading's Δθ noise: σ through the column's slope dZ/dΔF, at the sample or at the row
    rows, z = np.asarray(tmap.row_dF, float), np.asarray(tmap.z, float)
    slope = np.gradient(z[:, j], rows)
    rng = np.random.default_rng(0)
    noisy_s = sdt + rng.normal(size=(DRAWS, 3)) * SIGMA * np.interp(sdF, rows, slope)
    noisy_z = np.repeat(z[None], DRAWS, axis=0)
    noisy_z[:, :, j] += rng.normal(size=(DRAWS, len(rows))) * SIGMA * slope
    one = jax.jit(
        jax.vmap(lambda zz, s: estimate_unchecked(tmap._replace(z=zz), sdF, s, 4.5, 10.0).dtheta)
    )
    samples_only = np.asarray(one(np.repeat(z[None], DRAWS, axis=0), noisy_s))
    column_only = np.asarray(one(noisy_z, np.repeat(sdt[None], DRAWS, axis=0)))
    want = np.sqrt(np.var(samples_only) + np.var(column_only))
    assert rec["dtheta_std"] == pytest.approx(want, rel=0.06)
    assert rec["dtheta_std"] > 0 and np.mean(samples_only) == pytest.approx(rec["dtheta"], rel=1e-3)


@pytest.mark.parametrize("sigma", [0.02, 0.03])
def test_the_error_is_within_two_dtheta_std(tmp_path, capsys, sigma):
    """A robot's bags (examples/robot_bag_study.py, a stiff object, F = k d + c d^3 at 10 N
    by 0.03-0.06 mm, among the training and the new ones): |Δθ_T - law| <= 2 dtheta_std for
    every press, estimated and streamed at U = 0."""
    pytest.importorskip("rosbags")
    mod = study()
    truth = mod.write_bags(str(tmp_path), seed=1, sigma=sigma, new=2, stiff=1)
    m = str(tmp_path / "map.npz")
    learn = ["learn", str(tmp_path / "train_bag"), "--out", m, "--joint", "finger_joint"]
    assert cli.main([*learn, "--contact-force", "0.2", "--noise", str(sigma)]) == 0
    want = np.array(
        [mod.deformation(law, 5.0) - mod.deformation(law, 0.2) for law in truth["session"]]
    )
    assert [law[0] for law in truth["session"]].count("stiff") == 2 and min(want) < 0.03
    capsys.readouterr()
    bag = str(tmp_path / "session_bag")
    for argv in (
        ["estimate", m, bag, "--force", "5", "--json"],
        ["stream", m, bag, "--force", "5", "--umbral", "0", "--json"],
    ):
        assert cli.main(argv) == 0
        rows = json.loads(capsys.readouterr().out)
        assert len(rows) == len(want) == 12
        err = np.abs(np.array([r["dtheta"] for r in rows]) - want)
        std = np.array([r["dtheta_std"] for r in rows])
        assert np.all(err <= 2 * std), (argv[0], err / std)
