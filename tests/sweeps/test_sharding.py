"""Sharded sweep on 4 forced host devices equals the single-device sweep (run in subprocesses)."""

import csv
import os
import subprocess
import sys
import textwrap

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _run(args, devices=4, code=None):
    env = dict(
        os.environ,
        XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}",
        JAX_PLATFORMS="cpu",
    )
    cmd = [sys.executable, "-c", code] if code else [sys.executable, "-m", "sweeps.umbral", *args]
    res = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    return res.stdout


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    d = tmp_path_factory.mktemp("shard")
    common = [
        "--objects",
        "37",
        "--umbrals",
        "0,10,50,100,1000",
        "--seeds",
        "2",
        "--no-progress",
        "--no-plot",
    ]
    _run([*common, "--devices", "1", "--out", str(d / "one")])
    _run([*common, "--devices", "all", "--out", str(d / "all")])
    return d


def test_sharded_csv_equals_single_device(sweeps):
    one, many = _rows(sweeps / "one" / "umbral.csv"), _rows(sweeps / "all" / "umbral.csv")
    assert len(one) == len(many) == 10
    for a, b in zip(one, many):
        assert a["objects"] == b["objects"] == "37"  # padding never reaches the statistics
        for k in a:
            # float32 rounding only: one ulp of Δθ (~1e-7 relative) moves an error in percent by
            # ~1e-5
            assert float(a[k]) == pytest.approx(float(b[k]), rel=1e-4, abs=5e-5), k


def test_arrays_are_really_split():
    code = textwrap.dedent("""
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
        print("ok")
    """)
    assert _run([], code=code).strip().endswith("ok")
