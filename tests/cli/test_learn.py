"""``stiffjax learn`` on real-looking CSV logs: presses, noise, flags, warnings."""

import json

import numpy as np
import pytest

import stiffjax as sj
from stiffjax import cli, laws
from stiffjax.cli import press
from stiffjax.cli.readings import isotonic, press_grid

from .files import write_curves


@pytest.mark.parametrize(
    "content, match",
    [
        ("", "empty"),
        ("object,dF\nA,1\n", "missing column"),
        ("object,dF,dtheta\nA,1,x\nA,2,2\n", "row 2: column dtheta is 'x', not a number"),
        ("object,dF,dtheta\nA,1,1\nA,0.5,2\nB,1,1\nB,2,2\n", "row 3: object 'A': dF falls"),
        ("object,dF,dtheta\nA,1,1\nA,2,1\nB,1,1\nB,2,2\n", "dtheta 1.0 does not increase"),
        ("object,dF,dtheta\nA,1,1\nA,2,2\n", "needs >= 2 training objects"),
        ("object,dF,dtheta\nA,1,1\nB,1,1\nA,2,2\nB,2,2\n", "not together"),
    ],
)
def test_learn_bad_files(tmp_path, capsys, content, match):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    out = tmp_path / "map.npz"
    assert cli.main(["learn", str(f), "--out", str(out), "--strict"]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert match in err and str(f) in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def _noisy_log(path, sigma, seed=0, dip_at=None, dip_len=1, dip=10):
    """Power-law presses read by a noisy sensor (ΔF may dip and start below 0), one repeated Δθ;
    ``dip_at``: object 1 falls by ``dip`` sigma for ``dip_len`` readings there."""
    rng = np.random.default_rng(seed)
    lines, raw = ["object,dF,dtheta"], []
    for o, k in enumerate([0.5, 1.0, 2.0, 4.0]):
        th = np.linspace(0.0, 10.0, 40)
        th[5] = th[4]  # the encoder did not move between two readings
        f = k * th**1.5 / 10 + rng.normal(0.0, sigma, th.size)
        if dip_at is not None and o == 1:
            f[dip_at : dip_at + dip_len] -= dip * sigma
        raw.append((f, th))
        lines += [f"obj{o},{a:.6f},{b:.6f}" for a, b in zip(f, th)]
    path.write_text("\n".join(lines) + "\n")
    return raw


def test_isotonic_is_scipys():
    """The pool-adjacent-violators fit against scipy's isotonic regression (weights too)."""
    iso = pytest.importorskip("scipy.optimize").isotonic_regression
    rng = np.random.default_rng(4)
    for n in (1, 2, 7, 50, 300):
        y = np.cumsum(rng.normal(0.1, 1.0, n))
        w = rng.uniform(0.5, 3.0, n)
        np.testing.assert_allclose(isotonic(y), iso(y).x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(isotonic(y, w), iso(y, weights=w).x, rtol=1e-12, atol=1e-12)


def test_noisy_sensor_logs_learn_as_isotonic_fit(tmp_path, capsys):
    iso = pytest.importorskip("scipy.optimize").isotonic_regression
    log, out = tmp_path / "curves.csv", tmp_path / "map.npz"
    raw = _noisy_log(log, 0.02)
    assert cli.main(["learn", str(log), "--out", str(out), "--strict"]) == cli.EXIT_BAD_INPUT
    assert "--noise SIGMA" in capsys.readouterr().err and not out.exists()
    assert cli.main(["learn", str(log), "--out", str(out), "--noise", "0.02"]) == 0
    # reference: readings to 6 decimals, clipped at 0, the repeated Δθ merged (the mean of its
    # two readings), scipy's isotonic regression (weights: readings merged), resampled
    ref_dF, ref_dt = [], []
    for f, th in raw:
        f = np.clip(np.round(f, 6), 0.0, None)
        merged = np.concatenate([f[:4], [(f[4] + f[5]) / 2], f[6:]])
        w = np.concatenate([np.ones(4), [2.0], np.ones(34)])
        res = iso(merged, weights=w)
        th = np.delete(np.round(th, 6), 5)
        # one point per pooled block: its fitted ΔF at its readings' mean Δθ
        blocks = zip(res.blocks[:-1], res.blocks[1:])
        fit = np.array([max(res.x[a], 0.0) for a, _ in zip(res.blocks[:-1], res.blocks[1:])])
        cen = np.array([np.average(th[a:b], weights=w[a:b]) for a, b in blocks])
        ref_dF.append(fit)
        ref_dt.append(cen)
    points = max(len(g) for g in ref_dt)
    grids = [np.linspace(g[0], g[-1], points) for g in ref_dt]
    ref_dF = [np.interp(g, r, f) for g, r, f in zip(grids, ref_dt, ref_dF)]
    ref = sj.learn_map(np.array(ref_dF), np.array(grids), rows=64, capacity=64)
    got = sj.load_map(out)
    np.testing.assert_allclose(np.asarray(got.z), np.asarray(ref.z), rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(np.asarray(got.active), np.asarray(ref.active))


def test_one_deep_reading_is_noise_a_sustained_fall_a_back_off(tmp_path, capsys):
    log, out = tmp_path / "curves.csv", tmp_path / "m.npz"
    _noisy_log(log, 0.02, dip_at=20)  # one reading 10 sigma down: noise, not a back-off
    assert cli.main(["learn", str(log), "--out", str(out), "--noise", "0.02", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["skipped"] == []
    # 5 readings 0.8 N down (the press rises 0.45 N over them): the press backed off
    _noisy_log(log, 0.02, dip_at=20, dip_len=5, dip=40)
    assert cli.main(["learn", str(log), "--out", str(out), "--noise", "0.02", "--strict"]) == 2
    err = capsys.readouterr().err
    assert (
        "row 62: object 'obj1'" in err
    )  # reading 20 of obj1 (rows 42..81) and "backed off" in err and len(err.splitlines()) == 1
    # without --strict the press is skipped with a warning, and listed
    assert cli.main(["learn", str(log), "--out", str(out), "--noise", "0.02", "--json"]) == 0
    io = capsys.readouterr()
    info = json.loads(io.out)
    assert info["objects"] == ["obj0", "obj2", "obj3"]
    assert [(r["label"], r["at"]) for r in info["skipped"]] == [("obj1", "row 62")]
    assert "backed off" in io.err and "press skipped" in io.err


def test_noisy_samples_down_to_six_sigma_below_contact(tmp_path, capsys):
    log = tmp_path / "curves.csv"
    _noisy_log(log, 0.02)
    assert cli.main(["learn", str(log), "--out", str(tmp_path / "m.npz"), "--noise", "0.02"]) == 0
    s = tmp_path / "s.csv"
    s.write_text("dF,dtheta\n-0.03,0.5\n0.3,1.6\n0.9,3.2\n")
    m = str(tmp_path / "m.npz")
    # the map was read at sigma 0.02: another --noise is refused in one line
    assert cli.main(["estimate", m, str(s), "--force", "1.0", "--noise", "0.01"]) == 2
    err = capsys.readouterr().err
    assert "--noise 0.01 conflicts with" in err and "learned with --noise 0.02" in err
    plain = str(tmp_path / "plain.npz")  # the same map saved from Python: no provenance
    sj.save_map(plain, sj.load_map(m))
    assert cli.main(["estimate", plain, str(s), "--force", "1.0", "--json"]) == 2
    assert "--noise SIGMA" in capsys.readouterr().err
    assert cli.main(["estimate", plain, str(s), "--force", "1.0", "--noise", "0.0049"]) == 2
    assert "more than 6 sigma" in capsys.readouterr().err
    capsys.readouterr()
    # --noise: the map's (0.02, stored by learn)
    assert cli.main(["estimate", m, str(s), "--force", "1.0", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    ref = sj.estimate(sj.load_map(m), np.array([0.0, 0.3, 0.9]), np.array([0.5, 1.6, 3.2]), 1.0)
    assert res["dtheta"] == pytest.approx(float(ref.dtheta), rel=1e-6)


@pytest.mark.parametrize("below, ok", [(5.9, True), (6.1, False)])
def test_noise_allowance_is_six_sigma_below_zero(tmp_path, capsys, below, ok):
    sigma = 0.05
    th = np.linspace(0.0, 5.0, 11)
    f = np.linspace(0.0, 4.0, 11)
    f[6] = f[5] - 10 * sigma  # one reading far below the press: noise (no sustained fall)
    g = np.linspace(0.0, 3.0, 11)
    g[0] = -below * sigma  # a first reading below F_0
    rows = [f"A,{a:.6f},{b:.6f}" for a, b in zip(f, th)] + [
        f"B,{a:.6f},{b:.6f}" for a, b in zip(g, th)
    ]
    log = tmp_path / "c.csv"
    log.write_text("object,dF,dtheta\n" + "\n".join(rows) + "\n")
    argv = ["learn", str(log), "--out", str(tmp_path / "m.npz"), "--noise", str(sigma)]
    rc = cli.main([*argv, "--strict"])
    assert (rc == 0) == ok and (tmp_path / "m.npz").exists() == ok
    if not ok:
        assert "6 sigma" in capsys.readouterr().err


def test_noise_only_press_is_refused(tmp_path, capsys):
    """The running maximum of pure noise creeps up: a rise within 4 sigma is no press."""
    rng = np.random.default_rng(1)
    th = np.linspace(0.0, 5.0, 20)
    rows = [f"A,{a:.6f},{b:.6f}" for a, b in zip(np.linspace(0, 4, 20), th)]
    rows += [f"B,{abs(a):.6f},{b:.6f}" for a, b in zip(rng.normal(0, 0.02, 20), th)]
    log = tmp_path / "c.csv"
    log.write_text("object,dF,dtheta\n" + "\n".join(rows) + "\n")
    assert cli.main(["learn", str(log), "--out", str(tmp_path / "m.npz"), "--noise", "0.1"]) == 2
    assert "no force increase" in capsys.readouterr().err and not (tmp_path / "m.npz").exists()


def test_learn_flags_checked_first_and_named(tmp_path, capsys):
    log = tmp_path / "nocurves.csv"
    for flags, match in [
        (["--rows", "1"], "--rows must be >= 2"),
        (["--points", "-5"], "--points must be >= 2"),
        (["--capacity", "-1"], "--capacity must be >= 0"),
        (["--dF-max", "nan"], "--dF-max must be a positive, finite"),
    ]:
        assert (
            cli.main(["learn", str(log), "--out", str(tmp_path / "m.npz"), *flags])
            == cli.EXIT_BAD_INPUT
        )
        err = capsys.readouterr().err
        assert match in err and "cannot open" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "m.npz").exists()


def test_learn_warns_about_a_short_press(tmp_path, capsys):
    objs = laws.training_objects(6)
    log, out = tmp_path / "curves.csv", tmp_path / "map.npz"
    write_curves(log, objs, stop={3: 4.6})
    capsys.readouterr()
    assert cli.main(["learn", str(log), "--out", str(out), "--json"]) == 0
    io = capsys.readouterr()
    info = json.loads(io.out)
    assert info["dF_max"] < 4.6 and len(io.err.strip().splitlines()) == 1
    assert (
        "warning" in io.err
        and f"'obj3' (top dF {info['dF_max']:.4g})" in io.err
        and "'obj2'" not in io.err
    )
    assert (
        "median top force 10" in io.err and "press it through the full range or drop it" in io.err
    )
    # the warning changes nothing: the same map as the library learns from the same presses
    found = press.presses(press.Source(str(log), False, 0.0, 0.0, False)).presses
    ref = sj.learn_map(*press_grid(found, 20), rows=64, capacity=64)
    np.testing.assert_array_equal(np.asarray(sj.load_map(out).z), np.asarray(ref.z))
    write_curves(log, objs)  # full presses: no warning
    assert cli.main(["learn", str(log), "--out", str(out)]) == 0 and capsys.readouterr().err == ""


def test_learn_warns_when_dF_max_extrapolates_presses(tmp_path, capsys):
    objs = laws.training_objects(6)
    log, out = tmp_path / "curves.csv", tmp_path / "map.npz"
    write_curves(log, objs, stop={3: 4.6})
    capsys.readouterr()
    assert cli.main(["learn", str(log), "--out", str(out), "--dF-max", "8"]) == 0
    err = capsys.readouterr().err
    assert (
        "--dF-max 8 is above the top force of 1 object" in err
        and "'obj3'" in err
        and "'obj2'" not in err
    )
    write_curves(log, objs)  # every press reaches 8 N: no warning
    assert (
        cli.main(["learn", str(log), "--out", str(out), "--dF-max", "8"]) == 0
        and capsys.readouterr().err == ""
    )
