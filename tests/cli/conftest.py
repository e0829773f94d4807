"""Fixtures shared by the command-line tests: one learned map and one set of grasps."""

import jax
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import cli, laws

from .files import write_curves


@pytest.fixture(scope="package")
def learned(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    objs = laws.training_objects(6)
    write_curves(d / "curves.csv", objs)
    assert cli.main(["learn", str(d / "curves.csv"), "--out", str(d / "map.npz")]) == 0
    return d, objs


@pytest.fixture(scope="package")
def grasps(learned):
    """Two training objects and three drawn ones, sampled at 3 and at 4 force levels: {n: [(dF,
    dtheta)]}."""
    _, objs = learned
    known = jax.tree_util.tree_map(lambda x: x[np.array([1, 4])], objs)
    drawn = jax.jit(laws.sample_objects, static_argnums=1)(
        jax.random.PRNGKey(7), 3
    )  # jit: eager is ~1 s
    both = jax.tree_util.tree_map(lambda a, b: np.concatenate([a, b]), known, drawn)
    out = {}
    for n in (3, 4):
        sdF, sdt = jax.jit(laws.force_samples)(both, sj.force_levels(10.0, n))
        # the values the CSV holds (6 decimals), read back as the CLI reads them
        out[n] = [
            ([float(f"{a:.6f}") for a in f], [float(f"{b:.6f}") for b in d])
            for f, d in zip(np.asarray(sdF), np.asarray(sdt))
        ]
    return out
