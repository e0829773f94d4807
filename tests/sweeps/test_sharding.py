"""The sweep sharded over 4 forced host devices (one subprocess) equals the sweep on this
process's one device (tests/sweeps/conftest.py's reference); the arrays are really split."""

import csv
import os
import subprocess
import sys
import textwrap

import pytest

from .conftest import MULTI_SWEEP

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _run(code, devices=4):
    """``python -c code`` with ``devices`` forced host devices; its stdout."""
    env = dict(
        os.environ,
        XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}",
        JAX_PLATFORMS="cpu",
    )
    cmd = [sys.executable, "-c", code]
    res = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    return res.stdout


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


# the reference's options with every U in one estimation call (sharded over the 4 devices)
at = MULTI_SWEEP.index("--u-batch")
SWEEP = MULTI_SWEEP[:at] + MULTI_SWEEP[at + 2 :]


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory, one_device_sweep):
    """The one-device reference (tests/sweeps/conftest.py), and the sweep sharded over 4 forced
    host devices in one subprocess, which also checks how the arrays are split (prints "ok")."""
    d = tmp_path_factory.mktemp("shard")
    sharded = f"umbral.main({[*SWEEP, '--devices', 'all', '--out', str(d / 'all')]!r})"
    out = _run(SPLIT_CHECK + "\nfrom sweeps import umbral\n" + sharded + "\nprint('ok')\n")
    return one_device_sweep, d / "all", out


def test_sharded_csv_equals_single_device(sweeps):
    one, many, _ = sweeps
    one, many = _rows(one / "umbral.csv"), _rows(many / "umbral.csv")
    assert len(one) == len(many) == 15
    for a, b in zip(one, many):
        assert a["objects"] == b["objects"] == "37"  # padding never reaches the statistics
        for k in a:
            # float32 rounding only: one ulp of Δθ (~1e-7 relative) moves an error in percent by
            # ~1e-5
            assert float(a[k]) == pytest.approx(float(b[k]), rel=1e-4, abs=5e-5), k


def test_arrays_are_really_split(sweeps):
    *_, out = sweeps
    assert out.strip().splitlines()[-1] == "ok" and "split ok" in out


SPLIT_CHECK = textwrap.dedent("""
    import jax, numpy as np
    import stiffjax as sj
    from stiffjax import laws
    from sweeps import sharding
    assert len(jax.devices()) == 4
    mesh = sharding.make_mesh("all")
    objs = laws.sample_objects(jax.random.PRNGKey(0), 37)
    sh, n = sharding.shard_leading(objs, mesh)
    assert n == 37 and sh.p1.shape == (40,)
    assert len(sh.p1.sharding.device_set) == 4
    assert {s.data.shape for s in sh.p1.addressable_shards} == {(10,)}
    f = laws.force(sh, 3.0)                      # the physics stays split
    assert len(f.sharding.device_set) == 4
    assert {s.data.shape for s in f.addressable_shards} == {(10,)}
    # the U sweep: streams split over devices, result equal to one device
    train = laws.training_objects(4)
    tmap = sj.learn_map(*laws.learning_curves(train, 10.0, 16), rows=16, capacity=50)
    sdF, sdt = laws.force_samples(objs, sj.force_levels(10.0, 3))
    st = sj.Stream(sdF, sdt, *laws.learning_curves(objs, 10.0, 16), jax.numpy.full(37, 6.0))
    us = np.array([0., 20., 60., 100., 300.], np.float32)
    out = sharding.sharded_sweep(tmap, st, us)
    ref = jax.vmap(sj.run_stream, in_axes=(None, None, 0))(tmap, st, us)
    np.testing.assert_allclose(out.dtheta, ref.dtheta, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(out.map_size, ref.map_size)
    assert out.dtheta.shape == (5, 37)
    print("split ok")
""")
