"""``stiffjax stream``: the paper's loop on a log, against ``sj.run_stream`` and a plain loop."""

import csv
import io
import json

import jax
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import cli, laws

from .files import write_curves, write_stream_log

UMBRALS = [0.0, 10.0, 100.0]


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A map of 6 training objects with room for 6 more, and 8 drawn objects to stream."""
    d = tmp_path_factory.mktemp("stream")
    write_curves(d / "curves.csv", laws.training_objects(6))
    assert (
        cli.main(["learn", str(d / "curves.csv"), "--out", str(d / "map.npz"), "--capacity", "12"])
        == 0
    )
    drawn = jax.jit(laws.sample_objects, static_argnums=1)(jax.random.PRNGKey(5), 8)
    return d, drawn


def run_json(capsys, *argv):
    capsys.readouterr()
    assert cli.main(["stream", *map(str, argv), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_stream_of_pressed_objects_is_run_stream(base, tmp_path, capsys):
    d, drawn = base
    log = tmp_path / "log.csv"
    vals = write_stream_log(log, drawn, [True] * 8)
    rows = run_json(capsys, d / "map.npz", log, "--force", "6", "--umbral", "0,10,100")
    tmap = sj.load_map(d / "map.npz")
    st = sj.Stream(
        np.stack([v[1] for v in vals]),
        np.stack([v[2] for v in vals]),
        np.stack([v[3] for v in vals]),
        np.stack([v[4] for v in vals]),
        np.full(8, 6.0),
    )
    ref = jax.jit(jax.vmap(sj.run_stream, in_axes=(None, None, 0)))(tmap, st, np.array(UMBRALS))
    assert [(r["umbral"], r["object"]) for r in rows] == [(u, v[0]) for u in UMBRALS for v in vals]
    got = {k: np.array([r[k] for r in rows]).reshape(3, 8) for k in rows[0]}
    np.testing.assert_allclose(got["dtheta"], np.asarray(ref.dtheta), rtol=1e-5)
    np.testing.assert_allclose(got["dp"], np.asarray(ref.dp), rtol=1e-5)
    for k in ("column", "novel", "map_size", "status"):
        np.testing.assert_array_equal(got[k], np.asarray(getattr(ref, k)), err_msg=k)
    np.testing.assert_array_equal(got["learned"], np.asarray(ref.added))
    assert got["novel"][0].all() and not got["learned"][2].all()  # U = 0 learns all; 100 not


def plain_loop(tmap, vals, target, u, points=20):
    """The paper's loop written out: estimate, and if novel with a press, add it and read it."""
    est = jax.jit(sj.estimate, static_argnames=("order", "norm", "extrapolate"))
    # (a float32 press may stop one rounding below the top: add_curve would refuse it)
    add = jax.jit(sj.add_curve, static_argnames="extrapolate")
    out = []
    for _, s_dF, s_dt, p_dF, p_dt in vals:
        e = est(tmap, s_dF, s_dt, target, u)
        d, col, learned = float(e.dtheta), int(e.column), False
        if bool(e.novel) and p_dF is not None:
            g = np.linspace(p_dt[0], p_dt[-1], points)
            col = int(tmap.size)
            tmap = add(tmap, np.interp(g, p_dt, p_dF), g, extrapolate=True)
            d, learned = float(sj.read_cell(tmap, target, col)), True
        out.append((d, float(e.dp), col, bool(e.novel), learned, int(tmap.size)))
    return out, tmap


def test_objects_without_a_press_are_estimated_never_learned(base, tmp_path, capsys):
    d, drawn = base
    log = tmp_path / "log.csv"
    pressed = [True, False, True, True, False, True, False, True]
    vals = write_stream_log(log, drawn, pressed)
    tmap = sj.load_map(d / "map.npz")
    for u in (0.0, 100.0):
        grown = tmp_path / f"grown{u:g}.npz"
        rows = run_json(
            capsys, d / "map.npz", log, "--force", "6", "--umbral", u, "--out-map", grown
        )
        ref, ref_map = plain_loop(tmap, vals, 6.0, u)
        for r, v, (dt, dp, col, novel, learned, size) in zip(rows, vals, ref):
            assert r["dtheta"] == pytest.approx(dt, rel=1e-5) and r["dp"] == pytest.approx(
                dp, rel=1e-5
            )
            assert (r["column"], r["novel"], r["learned"], r["map_size"]) == (
                col,
                novel,
                learned,
                size,
            )
            assert r["object"] == v[0] and r["pressed"] == (v[3] is not None)
        got = sj.load_map(grown)
        np.testing.assert_allclose(np.asarray(got.z), np.asarray(ref_map.z), rtol=1e-5, atol=1e-6)
        assert int(got.size) == int(ref_map.size)
        added = [r["object"] for r in rows if r["learned"]]
        assert sj.load_map_labels(grown) == sj.load_map_labels(d / "map.npz") + added
    # at U = 0 every object is novel: the unpressed ones are estimated, not learned
    rows0 = run_json(capsys, d / "map.npz", log, "--force", "6", "--umbral", "0")
    assert [r["learned"] for r in rows0] == pressed and all(r["novel"] for r in rows0)


def test_fig6_of_the_log(base, tmp_path, capsys):
    d, drawn = base
    log = tmp_path / "log.csv"
    pressed = [True, False, True, True, False, True, False, True]
    vals = write_stream_log(log, drawn, pressed)
    out = tmp_path / "per_object.csv"
    capsys.readouterr()
    assert (
        cli.main(
            [
                "stream",
                str(d / "map.npz"),
                str(log),
                "--force",
                "6",
                "--umbral",
                "0,10,100",
                "--out",
                str(out),
                "--fig6",
                str(tmp_path / "fig"),
            ]
        )
        == 0
    )
    summary = capsys.readouterr().out.splitlines()
    assert len(summary) == 3 and summary[0].startswith("U 0 %: 8 of 8 objects novel, 5 learned")
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    fig = list(csv.DictReader(io.StringIO((tmp_path / "fig" / "fig6.csv").read_text())))
    assert [float(r["umbral_percent"]) for r in fig] == UMBRALS
    for f in fig:
        mine = [r for r in rows if float(r["umbral"]) == float(f["umbral_percent"])]
        errors = []
        for r, v in zip(mine, vals):
            if v[3] is None:
                assert r["measured_dtheta"] == "" and r["error_percent"] == ""
                continue
            m = np.interp(6.0, v[3], v[4])  # the object's own press at the target
            assert float(r["measured_dtheta"]) == pytest.approx(m, rel=1e-9)
            errors.append(abs(float(r["dtheta"]) - m) / m * 100)
        assert int(f["measured"]) == 5 and int(f["learned"]) == sum(
            r["learned"] == "true" for r in mine
        )
        assert float(f["error_percent_median"]) == pytest.approx(np.median(errors), rel=1e-6)
        assert int(f["map_size"]) == 6 + int(f["learned"])
    assert (tmp_path / "fig" / "fig6.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "edit, flags, match",
    [
        (
            lambda t: t.replace("o1,sample", "o1,smaple", 1),
            [],
            "column kind is 'smaple'; use sample",
        ),
        (lambda t: t + "o9,press,1,1\no9,press,2,2\n", [], "object 'o9' has no sample rows"),
        (
            lambda t: "\n".join(line for i, line in enumerate(t.split("\n")) if i != 3),
            [],
            "object 'o1' has 3 samples, the first object 'o0' 2",
        ),
        (
            lambda t: t,
            ["--umbral", "0,10", "--out-map", "x.npz"],
            "--out-map writes one grown map: give one --umbral value",
        ),
        (lambda t: t, ["--umbral", "0,ten"], "--umbral 0,ten: 'ten' is not a number"),
    ],
)
def test_stream_errors_name_the_row_and_fix(base, tmp_path, capsys, edit, flags, match):
    d, drawn = base
    log = tmp_path / "log.csv"
    write_stream_log(log, drawn, [True, False] + [True] * 6)
    log.write_text(edit(log.read_text()))
    argv = ["stream", str(d / "map.npz"), str(log), "--force", "6", *flags]
    assert cli.main(argv) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1, err


def test_a_pressed_object_not_learned_says_why(base, tmp_path, capsys):
    """A press short of the map's range: pressed=true, learned=false, and the reason."""
    d, drawn = base
    log = tmp_path / "log.csv"
    write_stream_log(log, drawn, [True, False] + [True] * 6)
    short = "o9,sample,1,1\no9,sample,2,2\no9,sample,3,3\no9,press,1,1\no9,press,5,2\n"
    log.write_text(log.read_text() + short)
    rows = run_json(capsys, d / "map.npz", log, "--force", "6", "--umbral", "0")
    o9 = rows[-1]
    assert o9["object"] == "o9" and o9["pressed"] and o9["novel"] and not o9["learned"]
    assert o9["learn_refused"].startswith("its press stops at dF 5, 5 short of the map's range")
    # at U = 0 every pressed object is learned while the map (capacity 12) has room
    assert [r["learned"] for r in rows[:8]] == [True, False] + [True] * 5 + [False]
    assert rows[7]["learn_refused"] == "map full" and rows[7]["pressed"]
    assert rows[1]["learn_refused"] == "" and not rows[1]["pressed"]  # samples only
