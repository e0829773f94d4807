"""``stiffjax estimate`` on real-looking CSV logs: one object, many objects, flags, errors."""

import csv
import io
import json

import jax
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import cli, laws
from stiffjax.estimator import UMBRAL_NORMS

from .files import write_log, write_samples


def test_learn_then_estimate_json(learned, capsys):
    d, objs = learned
    one = jax.tree_util.tree_map(lambda x: x[2:3], objs)  # a training object: recovered
    sdF, sdt = laws.force_samples(one, sj.force_levels(10.0, 3))
    (d / "s.csv").write_text(
        "dF,dtheta\n" + "\n".join(f"{a},{b}" for a, b in zip(sdF[0], sdt[0])) + "\n"
    )
    capsys.readouterr()
    assert (
        cli.main(["estimate", str(d / "map.npz"), str(d / "s.csv"), "--force", "6.0", "--json"])
        == 0
    )
    res = json.loads(capsys.readouterr().out)
    truth = float(laws.ground_truth(jax.tree_util.tree_map(lambda x: x[0], one), 6.0))
    assert res["column"] == 2 and not res["novel"] and res["status"] == "ok"
    assert abs(res["dtheta"] - truth) / truth < 5e-3


def test_estimate_bad_inputs(learned, tmp_path, capsys):
    d, _ = learned
    (tmp_path / "s.csv").write_text("dF,dtheta\n1,1\n")
    assert cli.main(["estimate", str(d / "map.npz"), str(tmp_path / "s.csv"), "--force", "5"]) == 2
    assert "one sample" in capsys.readouterr().err
    (tmp_path / "s.csv").write_text("dF,dtheta\n1,1\n2,2\n")
    assert (
        cli.main(["estimate", str(tmp_path / "nomap.npz"), str(tmp_path / "s.csv"), "--force", "5"])
        == 2
    )
    assert "no such map" in capsys.readouterr().err
    assert cli.main(["estimate", str(d / "map.npz"), str(tmp_path / "s.csv"), "--force", "50"]) == 2
    assert "above the learned range" in capsys.readouterr().err


@pytest.mark.parametrize(
    "flags, match",
    [
        (["--force", "nan"], "--force must be a positive, finite force [N], got nan"),
        (["--force", "-1"], "--force must be a positive, finite force [N], got -1.0"),
        (["--force", "5", "--contact-force", "6"], "--force 5 must be above --contact-force 6"),
        (["--force", "5", "--umbral", "-5"], "--umbral must be a finite percentage >= 0"),
        (["--force", "5", "--umbral", "inf"], "--umbral must be a finite percentage >= 0"),
        (
            ["--force", "5", "--order", "0", "--generator", "paper"],
            "--order must be >= 1 (the number of polynomial coefficients",
        ),
        (["--force", "5", "--noise", "-1"], "--noise must be"),
    ],
)
def test_estimate_flags_checked_first_and_named(tmp_path, capsys, flags, match):
    """A bad flag is named as the flag, before any file is read (neither file exists here)."""
    m, s = tmp_path / "nomap.npz", tmp_path / "samples.csv"
    assert cli.main(["estimate", str(m), str(s), *flags]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1
    assert str(s) not in err and "target_dF" not in err and "umbral (percent)" not in err


def test_estimate_flags_against_the_files_name_the_flag(learned, tmp_path, capsys):
    d, _ = learned
    s = tmp_path / "s.csv"
    write_samples(s)
    argv = ["estimate", str(d / "map.npz"), str(s), "--force", "5"]
    assert cli.main([*argv, "--order", "7"]) == 2  # a paper-path option without the paper path
    assert "--order 7 sets Eq. 5's least-squares polynomial" in capsys.readouterr().err
    assert cli.main([*argv, "--order", "7", "--generator", "paper"]) == 2
    err = capsys.readouterr().err
    assert (
        "--order 7 needs >= 7 samples, the file has 3" in err
        and str(s) in err
        and "polynomial order" not in err
    )
    assert cli.main(["estimate", str(d / "map.npz"), str(s), "--force", "50"]) == 2
    err = capsys.readouterr().err
    assert (
        "--force 50" in err and "above the learned range 0..10" in err and str(d / "map.npz") in err
    )
    assert "target_dF" not in err and "--extrapolate" in err


def test_help_documents_order_norm_rows(capsys):
    with pytest.raises(SystemExit):
        cli.main(["estimate", "--help"])
    out = " ".join(capsys.readouterr().out.split())  # unwrap argparse's lines
    assert "number of polynomial coefficients of Eq. 5" in out and "2 = a straight line" in out
    assert "{" + ",".join(UMBRAL_NORMS) + "}" in out and "what U = 100% stands for" in out
    with pytest.raises(SystemExit):
        cli.main(["learn", "--help"])
    assert "--rows ROWS dF rows of the map" in " ".join(capsys.readouterr().out.split())


def test_norm_choices_come_from_the_library(learned, tmp_path, capsys):
    d, _ = learned
    s = tmp_path / "s.csv"
    write_samples(s)
    with pytest.raises(SystemExit) as e:
        cli.main(["estimate", str(d / "map.npz"), str(s), "--force", "5", "--norm", "bogus"])
    err = capsys.readouterr().err
    assert (
        e.value.code == 2
        and "invalid choice: 'bogus'" in err
        and all(repr(n) in err for n in UMBRAL_NORMS)
    )
    for norm in UMBRAL_NORMS:
        assert (
            cli.main(["estimate", str(d / "map.npz"), str(s), "--force", "5", "--norm", norm]) == 0
        )


def test_non_map_file_is_named_as_such(learned, tmp_path, capsys):
    s = tmp_path / "samples.csv"
    write_samples(s)
    np.save(tmp_path / "arr.npy", np.ones(3))
    np.savez(tmp_path / "other.npz", a=np.ones(3))
    (tmp_path / "cut.npz").write_bytes(
        (learned[0] / "map.npz").read_bytes()[:100]
    )  # a truncated map
    for bad in [s, tmp_path / "arr.npy", tmp_path / "other.npz", tmp_path / "cut.npz", tmp_path]:
        assert cli.main(["estimate", str(bad), str(s), "--force", "5"]) == cli.EXIT_BAD_INPUT
        err = capsys.readouterr().err
        assert (
            f"{bad}: not a stiffjax map" in err
            and "stiffjax learn" in err
            and len(err.strip().splitlines()) == 1
        )
        assert "pickle" not in err and "cannot read" not in err


_estimate_one = jax.jit(
    sj.estimate, static_argnames=("order", "norm", "extrapolate")
)  # eager: ~3 s a shape


def _reference(learned, samples, targets):
    """``sj.estimate`` on each object's samples, one call per object."""
    tmap = sj.load_map(learned[0] / "map.npz")
    return [
        _estimate_one(tmap, np.array(f), np.array(d), t, 10.0)
        for (f, d), t in zip(samples, targets)
    ]


def _check_csv(out, labels, refs):
    rows = list(csv.DictReader(io.StringIO(out)))
    assert [r["object"] for r in rows] == labels  # input order
    assert list(rows[0]) == [
        *["object", "dtheta", "dp", "column", "novel", "status", "flags"],
        # a bag's contact point; Δθ_T's standard deviation; a skipped press
        *["theta0", "theta0_std", "theta_T", "dtheta_std", "refused"],
    ]
    for r, e in zip(rows, refs):
        assert r["theta0"] == r["theta_T"] == r["refused"] == ""  # a CSV file: increments only
        assert float(r["dtheta_std"]) == 0.0  # no --noise: exact readings
        assert float(r["dtheta"]) == pytest.approx(float(e.dtheta), rel=1e-5)
        assert float(r["dp"]) == pytest.approx(float(e.dp), rel=1e-5, abs=1e-6)
        assert int(r["column"]) == int(e.column) and r["novel"] == str(bool(e.novel)).lower()
        assert int(r["status"]) == int(e.status)
        assert r["flags"] == sj.describe_status(int(e.status)).replace("ok", "").replace(", ", "|")
    return rows


def test_estimate_many_objects_matches_estimate_per_object(learned, grasps, tmp_path, capsys):
    d, _ = learned
    labels = ["known-1", "known-4", "cup", "sponge", "ball"]
    samples = grasps[3]
    log = tmp_path / "log.csv"
    write_log(log, [(label, f, t) for label, (f, t) in zip(labels, samples)])
    refs = _reference(learned, samples, [6.0] * 5)
    assert not any(bool(e.novel) for e in refs[:2]) and any(
        bool(e.novel) for e in refs[2:]
    )  # both cases
    capsys.readouterr()
    assert cli.main(["estimate", str(d / "map.npz"), str(log), "--force", "6"]) == 0
    _check_csv(capsys.readouterr().out, labels, refs)
    assert cli.main(["estimate", str(d / "map.npz"), str(log), "--force", "6", "--json"]) == 0
    recs = json.loads(capsys.readouterr().out)
    assert [r["object"] for r in recs] == labels
    one = tmp_path / "one.csv"
    write_samples(one, list(zip(*samples[2])))
    assert cli.main(["estimate", str(d / "map.npz"), str(one), "--force", "6", "--json"]) == 0
    single = json.loads(capsys.readouterr().out)
    assert set(recs[2]) == {"object", *single} and recs[2]["column"] == single["column"]
    for r, e in zip(recs, refs):
        assert r["dtheta"] == pytest.approx(float(e.dtheta), rel=1e-5) and r["column"] == int(
            e.column
        )
        assert r["novel"] == bool(e.novel) and r["status"] == sj.describe_status(int(e.status))
        assert r["target_dF"] == 6.0 and r["umbral_percent"] == 10.0


def test_estimate_mixed_sample_counts_one_batch_per_count(
    learned, grasps, tmp_path, capsys, monkeypatch
):
    d, _ = learned
    counts = [3, 4, 4, 3, 4]
    samples = [grasps[n][k] for k, n in enumerate(counts)]
    labels = [f"g{k}" for k in range(5)]
    log = tmp_path / "log.csv"
    write_log(log, [(label, f, t) for label, (f, t) in zip(labels, samples)])
    refs = _reference(learned, samples, [5.0] * 5)
    calls = []
    batch = sj.estimate_batch

    def counted(tmap, dF, *a, **kw):
        calls.append(np.shape(dF))
        return batch(tmap, dF, *a, **kw)

    def per_object(*a, **kw):
        raise AssertionError("the CLI must batch the objects, not call estimate per object")

    monkeypatch.setattr(sj, "estimate_batch", counted)
    monkeypatch.setattr(sj, "estimate", per_object)
    capsys.readouterr()
    assert cli.main(["estimate", str(d / "map.npz"), str(log), "--force", "5"]) == 0
    _check_csv(capsys.readouterr().out, labels, refs)
    assert sorted(calls) == [(2, 3), (3, 4)]


def test_estimate_force_column_is_each_objects_target(learned, grasps, tmp_path, capsys):
    d, _ = learned
    labels = ["a", "b", "c", "d", "e"]
    forces = {"a": 3.5, "b": 5, "c": 6.25, "d": 8, "e": 9.5}
    samples = [grasps[3][0], grasps[4][1], grasps[3][2], grasps[3][3], grasps[4][4]]
    log = tmp_path / "log.csv"
    write_log(log, [(label, f, t) for label, (f, t) in zip(labels, samples)], force=forces)
    refs = _reference(learned, samples, [forces[k] - 0.5 for k in labels])
    capsys.readouterr()
    assert cli.main(["estimate", str(d / "map.npz"), str(log), "--contact-force", "0.5"]) == 0
    _check_csv(capsys.readouterr().out, labels, refs)
    assert (
        cli.main(["estimate", str(d / "map.npz"), str(log), "--contact-force", "0.5", "--json"])
        == 0
    )
    assert [r["target_dF"] for r in json.loads(capsys.readouterr().out)] == [
        forces[k] - 0.5 for k in labels
    ]


@pytest.mark.parametrize(
    "rows, flags, match",
    [
        (
            "A,1,1\nA,2,2\nB,1,1\nC,1,1\nC,2,2\n",
            ["--force", "5"],
            "row 5: object 'B' has a single sample; the estimator needs >= 2",
        ),
        (
            "A,1,1\nA,2,2\nB,1,1\nA,3,3\n",
            ["--force", "5"],
            "row 6: rows of object 'A' are not together",
        ),
        (
            "A,1,1,5\nA,2,2,5\nB,1,1,5\nB,2,2,6\n",
            [],
            "row 6: object 'B': force 6 differs from 5 (row 5)",
        ),
        ("A,1,1,5\nA,2,2,5\n", ["--force", "5"], "both --force 5 and a force column"),
        ("A,1,1\nA,2,2\n", [], "--force is required"),
        (
            "A,1,1,5\nA,2,2,5\nB,1,1,12\nB,2,2,12\n",
            [],
            "row 5: object 'B': force 12: the target dF",
        ),
        (
            "A,1,1\nA,2,2\nA,3,3\nB,1,1\nB,2,2\n",
            ["--force", "5", "--order", "3", "--generator", "paper"],
            "row 6: object 'B': --order 3 needs >= 3 samples, the object has 2",
        ),
        (
            "A,1,1\nA,2,2\nB,1,1\nB,11,2\n",
            ["--force", "5"],
            "row 6: object 'B': a sample's dF 11 is above",
        ),
        (
            "A,1,1\nA,2,2\nB,-0.01,1\nB,2,2\n",
            ["--force", "5"],
            "row 5: object 'B': column dF is -0.01",
        ),
        (
            "A,1,1,5\nA,2,2,5\nB,1,1,0.5\nB,2,2,0.5\n",
            ["--contact-force", "1"],
            "row 5: object 'B': column force 0.5 must be above --contact-force 1",
        ),
    ],
)
def test_estimate_many_objects_errors_name_the_object(
    learned, tmp_path, capsys, rows, flags, match
):
    d, _ = learned
    log = tmp_path / "log.csv"
    force = rows.splitlines()[0].count(",") == 3
    log.write_text("# grasps\nobject,dF,dtheta" + (",force" if force else "") + "\n" + rows)
    out = tmp_path / "res.csv"
    assert (
        cli.main(["estimate", str(d / "map.npz"), str(log), *flags, "--out", str(out)])
        == cli.EXIT_BAD_INPUT
    )
    io_ = capsys.readouterr()
    assert (
        match in io_.err
        and len(io_.err.strip().splitlines()) == 1
        and io_.out == ""
        and not out.exists()
    )
    assert "extrapolate=True" not in io_.err and "target_dF" not in io_.err


def test_estimate_noise_lets_an_objects_sample_dip_below_contact(learned, tmp_path, capsys):
    d, _ = learned
    log = tmp_path / "log.csv"
    log.write_text("object,dF,dtheta\nA,1,1\nA,2,2\nB,-0.01,1\nB,2,2\n")
    capsys.readouterr()
    assert (
        cli.main(["estimate", str(d / "map.npz"), str(log), "--force", "5", "--noise", "0.01"]) == 0
    )
    row = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))[1]
    ref = _reference(learned, [([0.0, 2.0], [1.0, 2.0])], [5.0])[0]
    assert row["object"] == "B" and float(row["dtheta"]) == pytest.approx(
        float(ref.dtheta), rel=1e-5
    )


def test_estimate_out_writes_the_file_not_stdout(learned, grasps, tmp_path, capsys):
    d, _ = learned
    log = tmp_path / "log.csv"
    write_log(log, [(f"g{k}", f, t) for k, (f, t) in enumerate(grasps[3])])
    for fmt in ([], ["--json"]):
        capsys.readouterr()
        assert cli.main(["estimate", str(d / "map.npz"), str(log), "--force", "6", *fmt]) == 0
        shown = capsys.readouterr().out
        out = tmp_path / "results" / ("r.json" if fmt else "r.csv")
        assert (
            cli.main(
                ["estimate", str(d / "map.npz"), str(log), "--force", "6", *fmt, "--out", str(out)]
            )
            == 0
        )
        io_ = capsys.readouterr()
        assert io_.out == "" and io_.err == "" and out.read_text() == shown
        assert [p.name for p in out.parent.iterdir() if p.name.startswith(".tmp-")] == []


def test_one_object_file_output_unchanged(learned, tmp_path, capsys):
    """No object column: the one-object text and JSON layout (and --force still needed)."""
    d, _ = learned
    s = tmp_path / "s.csv"
    write_samples(s)
    e = sj.estimate(
        sj.load_map(d / "map.npz"), np.array([1.0, 2, 3]), np.array([1.0, 2, 3]), 5.0, 10.0
    )
    assert bool(e.novel) and int(e.status) == 0
    text = (
        f"dtheta_T = {float(e.dtheta):.6g}  (target dF 5, nearest column {int(e.column)}, "
        f"DP {float(e.dp):.4g} vs U_abs {float(e.umbral_abs):.4g})\n"
        "novel object: DP > U; press it through the whole range and add it to the map\n"
    )
    rec = {
        "dtheta": float(e.dtheta),
        "dp": float(e.dp),
        "column": int(e.column),
        "novel": True,
        "umbral_percent": 10.0,
        "umbral_abs": float(e.umbral_abs),
        "target_dF": 5.0,
        "status": "ok",
        "theta0": None,  # a bag's press only: the joint's position at contact
        "theta0_std": None,
        "theta_T": None,
        "dtheta_std": 0.0,  # no --noise: exact readings
    }
    capsys.readouterr()
    assert cli.main(["estimate", str(d / "map.npz"), str(s), "--force", "5"]) == 0
    assert capsys.readouterr().out == text
    assert cli.main(["estimate", str(d / "map.npz"), str(s), "--force", "5", "--json"]) == 0
    assert capsys.readouterr().out == json.dumps(rec) + "\n"
    assert cli.main(["estimate", str(d / "map.npz"), str(s)]) == cli.EXIT_BAD_INPUT
    assert "--force is required" in capsys.readouterr().err


def test_one_object_file_with_a_force_column_warns_it_is_not_read(
    learned, grasps, tmp_path, capsys
):
    d, _ = learned
    s = tmp_path / "one.csv"
    f, t = grasps[3][0]
    s.write_text("dF,dtheta,force\n" + "".join(f"{a},{b},9\n" for a, b in zip(f, t)))
    capsys.readouterr()
    assert cli.main(["estimate", str(d / "map.npz"), str(s), "--force", "5", "--json"]) == 0
    io = capsys.readouterr()
    assert (
        json.loads(io.out)["target_dF"] == 5.0
        and "force column is ignored without an object column" in io.err
    )


def test_noise_aware_dp_takes_the_readings_noise_off_eq3(learned, tmp_path, capsys):
    """``--dp noise-aware`` against a training column j whose law is known: a sample within 3
    σ_θ of the column (σ_θ = √2 σ / the law's slope dF/dΔθ) counts as on it (DP 0, not novel,
    where Eq. 3 calls it novel); one 2 × 3 σ_θ off keeps Eq. 3 of the remaining 3 σ_θ; without
    noise it is Eq. 3's DP."""
    from stiffjax.cli import noise_dp

    d, objs = learned
    j, sigma, dF = 2, 0.05, np.array([2.0, 4.0, 6.0])
    tmap = sj.load_map(d / "map.npz")
    law = jax.tree_util.tree_map(lambda x: np.full(3, x[j]), objs)
    z, zp, zm = (np.asarray(laws.displacement(law, f), float) for f in (dF, dF + 1e-3, dF - 1e-3))
    band = 3.0 * np.sqrt(2.0) * sigma * (zp - zm) / 2e-3
    eq3 = jax.jit(sj.estimate)  # one compile for the three calls
    for shift, want in [(0.5, 0.0), (2.0, np.sqrt((z + band) ** 2 - z**2).max())]:
        dt = z + shift * band
        e = eq3(tmap, dF, dt, 6.0, 100.0)
        assert int(e.column) == j and float(e.dp) > 0
        got = noise_dp.dp(tmap, j, dF, dt, sigma)
        assert got == 0.0 if want == 0.0 else got == pytest.approx(want, rel=0.03)
        assert noise_dp.dp(tmap, j, dF, dt, 0.0) == pytest.approx(float(e.dp), rel=1e-4)
    # the command, at U half Eq. 3's DP: novel by Eq. 3, not by the noise-aware DP
    dt = z + 0.5 * band
    e = eq3(tmap, dF, dt, 6.0, 100.0)
    umbral = 0.5 * float(e.dp) / float(e.umbral_abs) * 100.0
    rows = "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in zip(dF, dt))
    (tmp_path / "s.csv").write_text(f"dF,dtheta\n{rows}\n")
    capsys.readouterr()
    argv = ["estimate", str(d / "map.npz"), str(tmp_path / "s.csv"), "--force", "6", "--json"]
    assert (
        cli.main([*argv, "--umbral", repr(umbral), "--noise", str(sigma), "--dp", "noise-aware"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert float(e.dp) > float(e.umbral_abs) * umbral / 100.0  # Eq. 3: novel at this U
    assert not out["novel"] and out["dp"] == 0.0 and out["column"] == j
    assert out["dtheta"] == pytest.approx(float(e.dtheta), rel=1e-6)
