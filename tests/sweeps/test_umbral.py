"""The Fig. 6 sweep script on the analytic objects: outputs, trends, resume after an interruption,
option checks, the programs compiled ahead (the MJX gripper's sweep: test_umbral_mjx.py)."""

import csv
import json
import os

import numpy as np
import pytest

import stiffjax as sj
from sweeps import umbral

SMALL = [
    "--objects",
    "60",
    "--umbrals",
    "0,20,100,1000",
    "--seeds",
    "2",
    "--u-batch",
    "2",
    "--no-progress",
]


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "full"
    umbral.main([*SMALL, "--out", str(out)])
    return out


def test_outputs_and_trends(done):
    rows = _rows(done / "umbral.csv")
    assert len(rows) == 8 and set(umbral.CSV_COLUMNS) <= set(rows[0])
    cfg = json.loads((done / "config.json").read_text())
    assert cfg["options"]["objects"] == 60 and "jax" in cfg["versions"]
    assert (done / "fig6.png").stat().st_size > 10_000
    by_u = {}
    for r in rows:
        by_u.setdefault(float(r["umbral_percent"]), []).append(r)
    size = [np.mean([int(r["map_size"]) for r in by_u[u]]) for u in sorted(by_u)]
    err = [np.mean([float(r["error_percent_median"]) for r in by_u[u]]) for u in sorted(by_u)]
    assert size[0] == 8 + 60 and size[-1] == 8 and np.all(np.diff(size) <= 0)
    assert err[0] < err[-1]
    # U = 0 learns every object: its error sits near the sensor floor, not the interpolation error
    assert err[0] < 0.2 * err[-1]


def test_resume_after_interrupt_gives_same_csv(done, tmp_path, monkeypatch):
    out = tmp_path / "resumed"
    monkeypatch.setenv("STIFFJAX_ABORT_AFTER_UNITS", "3")
    with pytest.raises(KeyboardInterrupt):
        umbral.main([*SMALL, "--out", str(out)])
    units = out / "units"  # resume units below the deliverables
    saved = {p: os.stat(units / p).st_mtime_ns for p in os.listdir(units) if p.endswith(".npz")}
    assert len(saved) == 3 and not (out / "umbral.csv").exists()
    assert not [p for p in os.listdir(out) if p.endswith(".npz")]
    monkeypatch.delenv("STIFFJAX_ABORT_AFTER_UNITS")
    umbral.main([*SMALL, "--out", str(out)])
    assert all(os.stat(units / p).st_mtime_ns == t for p, t in saved.items())  # nothing recomputed
    assert {"umbral.csv", "config.json", "fig6.png", "timing.json", "units"} <= set(os.listdir(out))
    assert (out / "umbral.csv").read_text() == (done / "umbral.csv").read_text()


def test_other_options_into_same_folder_refused(done):
    with pytest.raises(SystemExit, match="other options"):
        umbral.main([*SMALL, "--out", str(done), "--noise", "0.05"])


@pytest.mark.parametrize(
    "args, match",
    [
        (["--order", "4"], "--order"),
        (["--targets", "0.5,0.2"], "--targets"),
        (["--umbrals", "0,-5"], "--umbrals"),
        (["--umbrals", "0,x"], "comma-separated"),
        (
            ["--noise", "-1"],
            "--noise must be a finite sensor noise >= 0",
        ),  # ran to a plausible table before
        (["--saturation", "0"], "--saturation must be a force > 0"),
        (
            ["--max-force", "-1"],
            "--max-force must be a finite force > 0",
        ),  # failed later, naming the curves
        (["--u-batch", "-1"], "--u-batch and --chunk must be >= 0"),  # an IndexError before
        (["--families", "power,rubber"], r"--families: unknown families \['rubber'\]"),
    ],
)
def test_bad_options(tmp_path, args, match):
    with pytest.raises(SystemExit, match=match):
        umbral.main([*SMALL, "--out", str(tmp_path / "x"), *args])


def test_programs_compiled_ahead_get_the_shapes_the_sweep_calls_them_with(tmp_path, monkeypatch):
    """umbral.ahead_specs compiles learn_map, fit_position_policy, the stream sweep and
    stream_columns in the background: that only pays if its specs (shape, dtype, weak type, static
    options) are the calls'."""
    import jax

    from sweeps import rigs

    def spec(tree):
        return jax.tree_util.tree_map(  # a static option (an int) stands for itself
            lambda x: (
                (tuple(np.shape(x)), str(np.dtype(x.dtype)), bool(getattr(x, "weak_type", False)))
                if hasattr(x, "dtype")
                else x
            ),
            tree,
        )

    calls = {}

    def recording(name, f):
        def g(*a, **kw):
            calls.setdefault(name, (spec(a), kw))
            return f(*a, **kw)

        g.lower = f.lower  # compile_ahead lowers the real function
        return g

    for mod, name in (
        (rigs, "learn_map"),
        (rigs, "fit_position_policy"),
        (rigs, "stream_columns"),
        (umbral, "sweep_jit"),
    ):
        monkeypatch.setattr(mod, name, recording(name, getattr(mod, name)))
    argv = [*SMALL, "--no-plot", "--out", str(tmp_path / "s")]  # the shapes `done` compiled
    args = umbral.build_parser().parse_args(argv)
    ahead = umbral.ahead_specs(args, np.asarray([0, 20, 100, 1000], np.float32))
    umbral.main(argv)
    names = {"learn_map": 0, "fit_position_policy": 1, "sweep_jit": 2, "stream_columns": 3}
    for name, i in names.items():
        _, a, kw = ahead[i]
        assert calls[name] == (spec(a), kw), name


def test_library_refusal_is_one_line_not_a_traceback(tmp_path, monkeypatch, capsys):
    """A StiffjaxInputError raised inside a sweep ends it as SystemExit("error: <its message>")."""

    def refuse(args):
        sj.check_sensor(sj.SensorModel(noise_std=-1.0))

    monkeypatch.setattr(umbral, "run", refuse)
    with pytest.raises(
        SystemExit, match=r"^error: sensor.noise_std must be a finite value >= 0"
    ) as e:
        umbral.main([*SMALL, "--out", str(tmp_path / "x")])
    assert e.value.__cause__ is None and e.value.__suppress_context__


def test_resumed_sweep_starts_no_press_compile(done, monkeypatch):
    """Every press unit saved: the press program is not compiled in the background (it would only
    hold up the exit); the CSV is rewritten the same."""
    from sweeps import rigs

    calls = []
    monkeypatch.setattr(rigs.Rig, "start_compile", lambda self: calls.append(self.name))
    before = (done / "umbral.csv").read_text()
    umbral.main([*SMALL, "--out", str(done)])
    assert calls == [] and (done / "umbral.csv").read_text() == before


def test_stats_write_an_infinite_p95_as_inf(tmp_path):
    """Two of 20 estimates flagged (NaN): the p95 error at rank 18.05 lands on them, inf in the
    CSV; the median of the known 1..18 % errors and two infinities is (10 + 11) / 2."""
    from stiffjax import laws
    from stiffjax.sensor import IDEAL

    cdF, cdt = laws.learning_curves(laws.training_objects(4), 10.0, 16)
    tmap = sj.learn_map(cdF, cdt, rows=16, capacity=8)
    n = 20
    take = np.arange(n) % 4
    curves_dF, curves_dt = np.asarray(cdF)[take], np.asarray(cdt)[take]
    truth = curves_dt[:, 8].astype(np.float64)
    target = curves_dF[:, 8].astype(np.float64)
    err = np.array([*range(1, 19), np.nan, np.nan])
    ferr = np.arange(1.0, n + 1)  # every force reached: 1..20 %, p95 at rank 18.05 = 19.05 %
    data = {
        "truth": truth,
        "target_dF": target,
        "samples_dF": curves_dF[:, [2, 5, 8]],
        "samples_dtheta": curves_dt[:, [2, 5, 8]],
        "curves_dF": curves_dF,
        "curves_dtheta": curves_dt,
    }
    e = {
        "dtheta": (truth * (1 + err / 100))[None],
        "map_size": np.array([[4]]),
        "novel": np.zeros((1, n), bool),
        "dropped": np.array([0]),
    }
    force = (target * (1 + ferr / 100))[None]
    (row,) = umbral._stats(0, [0.0], e, force, data, tmap, IDEAL)
    assert row["error_percent_p95"] == np.inf
    assert row["error_percent_median"] == pytest.approx(10.5)
    assert row["force_error_percent_p95"] == pytest.approx(19.05)
    path = tmp_path / "umbral.csv"
    umbral.common.atomic_csv(str(path), [row], umbral.CSV_COLUMNS)
    (written,) = _rows(path)
    assert written["error_percent_p95"] == "inf" and written["force_error_percent_p95"] == "19.05"
