"""``stiffjax learn`` on real-looking CSV logs: presses, noise, flags, warnings."""

import json

import numpy as np
import pytest

import stiffjax as sj
from stiffjax import cli, laws
from stiffjax.cli.inputs import presses
from stiffjax.cli.readings import press_grid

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
    assert cli.main(["learn", str(f), "--out", str(out)]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert match in err and str(f) in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def _noisy_log(path, sigma, seed=0, dip_at=None):
    """Power-law presses read by a noisy sensor (ΔF may dip and start below 0), one repeated Δθ."""
    rng = np.random.default_rng(seed)
    lines, raw = ["object,dF,dtheta"], []
    for o, k in enumerate([0.5, 1.0, 2.0, 4.0]):
        th = np.linspace(0.0, 10.0, 40)
        th[5] = th[4]  # the encoder did not move between two readings
        f = k * th**1.5 / 10 + rng.normal(0.0, sigma, th.size)
        if dip_at is not None and o == 1:
            f[dip_at] -= 10 * sigma
        raw.append((f, th))
        lines += [f"obj{o},{a:.6f},{b:.6f}" for a, b in zip(f, th)]
    path.write_text("\n".join(lines) + "\n")
    return raw


def test_noisy_sensor_logs_learn_as_running_maximum(tmp_path, capsys):
    log, out = tmp_path / "curves.csv", tmp_path / "map.npz"
    raw = _noisy_log(log, 0.02)
    assert cli.main(["learn", str(log), "--out", str(out)]) == cli.EXIT_BAD_INPUT
    assert "--noise SIGMA" in capsys.readouterr().err and not out.exists()
    assert cli.main(["learn", str(log), "--out", str(out), "--noise", "0.02"]) == 0
    # reference: readings to 6 decimals, clipped at 0, running maximum, the repeated Δθ merged,
    # resampled
    ref_dF, ref_dt = [], []
    for f, th in raw:
        f = np.maximum.accumulate(np.clip(np.round(f, 6), 0.0, None))
        f, th = (
            np.delete(f, 4),
            np.delete(np.round(th, 6), 4),
        )  # reading 5 keeps the larger (running max)
        grid = np.linspace(th[0], th[-1], 39)
        ref_dF.append(np.interp(grid, th, f))
        ref_dt.append(grid)
    ref = sj.learn_map(np.array(ref_dF), np.array(ref_dt), rows=64, capacity=64)
    got = sj.load_map(out)
    np.testing.assert_allclose(np.asarray(got.z), np.asarray(ref.z), rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(np.asarray(got.active), np.asarray(ref.active))


def test_noisy_logs_still_refuse_an_unloading_and_far_negative_samples(tmp_path, capsys):
    log = tmp_path / "curves.csv"
    _noisy_log(log, 0.02, dip_at=20)  # a 10-sigma dip: the press backed off
    assert cli.main(["learn", str(log), "--out", str(tmp_path / "m.npz"), "--noise", "0.02"]) == 2
    assert "backed off" in capsys.readouterr().err
    _noisy_log(log, 0.02)
    assert cli.main(["learn", str(log), "--out", str(tmp_path / "m.npz"), "--noise", "0.02"]) == 0
    s = tmp_path / "s.csv"
    s.write_text("dF,dtheta\n-0.03,0.5\n0.3,1.6\n0.9,3.2\n")
    assert cli.main(["estimate", str(tmp_path / "m.npz"), str(s), "--force", "1.0", "--json"]) == 2
    assert "--noise SIGMA" in capsys.readouterr().err
    assert (
        cli.main(
            ["estimate", str(tmp_path / "m.npz"), str(s), "--force", "1.0", "--noise", "0.005"]
        )
        == 2
    )
    assert "more than 4 sigma" in capsys.readouterr().err
    capsys.readouterr()
    assert (
        cli.main(
            [
                "estimate",
                str(tmp_path / "m.npz"),
                str(s),
                "--force",
                "1.0",
                "--noise",
                "0.02",
                "--json",
            ]
        )
        == 0
    )
    res = json.loads(capsys.readouterr().out)
    ref = sj.estimate(
        sj.load_map(tmp_path / "m.npz"), np.array([0.0, 0.3, 0.9]), np.array([0.5, 1.6, 3.2]), 1.0
    )
    assert res["dtheta"] == pytest.approx(float(ref.dtheta), rel=1e-6)


@pytest.mark.parametrize("dip, ok", [(3.9, True), (4.1, False)])
def test_noise_allowance_is_four_sigma(tmp_path, capsys, dip, ok):
    sigma = 0.05
    th = np.linspace(0.0, 5.0, 11)
    f = np.linspace(0.0, 4.0, 11)
    f[6] = f[5] - dip * sigma  # a dip below the running maximum
    g = np.linspace(0.0, 3.0, 11)
    g[0] = -dip * sigma  # a first reading below F_0
    rows = [f"A,{a:.6f},{b:.6f}" for a, b in zip(f, th)] + [
        f"B,{a:.6f},{b:.6f}" for a, b in zip(g, th)
    ]
    log = tmp_path / "c.csv"
    log.write_text("object,dF,dtheta\n" + "\n".join(rows) + "\n")
    rc = cli.main(["learn", str(log), "--out", str(tmp_path / "m.npz"), "--noise", str(sigma)])
    assert (rc == 0) == ok and (tmp_path / "m.npz").exists() == ok
    if not ok:
        assert "4 sigma" in capsys.readouterr().err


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
    found = presses(str(log), None, 0.0)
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
