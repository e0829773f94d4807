"""sweeps.umbral (and sweeps.baseline_study's checks) on physics objects: the Fig. 6 sweep on the
finger's pin beds, and the sweeps refusing physics families without MJX.  The sweep's presses run
tests/sims/conftest.py's pin-bed program (the same platform and call shape N): the test runs in
its xdist group."""

import numpy as np
import pytest

sims = pytest.importorskip("sims")

N = 6  # tests/sims/conftest.py's N
GRID = (3, 3)  # tests/sims/support.py's GRID


@pytest.mark.xdist_group("physics")
def test_fig6_sweep_trains_on_mujoco_c(tmp_path, monkeypatch):
    """--train-engine c: the training beds are pressed on MuJoCo C in a worker process while the
    sweep loads; the press program runs the acquisitions' contact searches alone first, never
    the training presses; the map's curves are the press program's to the physics' precision
    (MJX pressing the same beds with the same key: each row within 2 % of the span, 0.2 %
    median, the moving-press bounds of tests/sims/test_cpress.py)."""
    import functools
    import importlib
    import json

    import jax

    from sims import physical, program
    from sweeps import common, umbral
    from sweeps import rigs as SP

    sim = sims.load("finger", objects="physics", chunk=N, grid=GRID)
    monkeypatch.setattr(SP, "load_rig", lambda *a, **k: SP.Rig("finger", sim.unit, sim))
    start = functools.partial(SP.start_training_presses, grid=GRID)
    monkeypatch.setattr(SP, "start_training_presses", start)
    argv = [
        "--platform", "finger", "--families", "foam,layered,viscoelastic", "--objects", "6",
        "--seeds", "2", "--train", "3", "--umbrals", "0,1e6", "--points", "16", "--rows",
        "16", "--no-plot", "--no-progress", "--out", str(tmp_path), "--train-engine", "c",
    ]  # fmt: skip
    importlib.import_module("sims.acquire")._CONTACTS.clear()
    with program.recording() as rec:
        rows = umbral.run(umbral.build_parser().parse_args(argv))
    assert json.loads((tmp_path / "config.json").read_text())["options"]["train_engine"] == "c"
    assert rec.calls[0]["search"] and rec.calls[0]["jobs"] == 12  # the two seeds' contacts
    assert not any(c["jobs"] in (3, 15) for c in rec.calls)  # no training press on MJX
    assert all(np.isfinite(r["error_percent_median"]) for r in rows)
    curves = common.load_unit(str(tmp_path / "units" / "train.npz"))
    beds = physical.training_objects(3, ("foam", "layered", "viscoelastic"), grid=GRID)
    key = jax.random.fold_in(jax.random.PRNGKey(0), umbral.TRAIN_KEY)
    _, mjx_dt = sims.learning_curves(sim, beds, 10.0, 16, key=key, batch=N)
    rel = np.abs(curves["curves_dtheta"] - mjx_dt) / mjx_dt[:, -1:]
    assert rel.max() < 0.02 and np.median(rel) < 2e-3, rel


@pytest.mark.xdist_group("physics")  # the finger's pin-bed program (tests/sims/conftest.py)
def test_fig6_sweep_runs_on_physics_objects(tmp_path, monkeypatch):
    """python -m sweeps.umbral --platform finger --families foam,layered,viscoelastic, small:
    the sweep's presses run the fixtures' program (same platform, call shape N)."""
    from sweeps import rigs as SP
    from sweeps import umbral

    sim = sims.load("finger", objects="physics", chunk=N, grid=GRID)

    def rig(name, families=None, sensing="moving", impl="jax"):
        return SP.Rig(name, sim.unit, sim)

    monkeypatch.setattr(SP, "load_rig", rig)

    def sweep(out):
        argv = [
            "--platform", "finger", "--families", "foam,layered,viscoelastic", "--objects", "6",
            "--seeds", "2", "--train", "3", "--umbrals", "0,1e6", "--points", "16", "--rows",
            "16", "--no-plot", "--no-progress", "--out", str(out),
        ]  # fmt: skip
        return umbral.run(umbral.build_parser().parse_args(argv))

    import importlib

    from sims import program

    acquisition = importlib.import_module("sims.acquire")
    acquisition._CONTACTS.clear()  # (other tests of the worker found some of these objects')
    with program.recording() as rec:
        rows = sweep(tmp_path / "fig6")
    assert any(c["mode"] == program.PRESS and c["jobs"] == 12 for c in rec.calls)
    # the training presses, each after its contact search in its slot, and the two seeds'
    # contact searches: one call of 15 rows
    assert rec.calls[0]["search"] and rec.calls[0]["jobs"] == 15 and rec.calls[0]["chained"] == 3
    assert [r["umbral_percent"] for r in rows] == [0.0, 1e6, 0.0, 1e6]
    assert all(r["objects"] >= 5 for r in rows)  # at most one dropped (flagged, counted)
    assert all(np.isfinite(r["error_percent_median"]) for r in rows)
    assert rows[0]["map_size"] == 3 + rows[0]["objects"]  # U = 0 learns every object
    assert rows[1]["map_size"] == 3
    # The contact points of the training objects and both seeds (15 objects), the two seeds'
    # chunks (12 objects, one call of 48) and their reaches were each run together: every unit
    # is what running it alone gives (contact points searched again, request by request).
    for name in ("_pending_objects", "_acquire_together", "_reach_together"):
        monkeypatch.setattr(umbral, name, lambda *a, **k: None)
    acquisition._CONTACTS.clear()
    assert sweep(tmp_path / "alone") == rows
    for name in ("sim_s0_c0", "sim_s1_c0", "reach_s0", "reach_s1"):
        together = np.load(tmp_path / "fig6" / "units" / f"{name}.npz")
        alone = np.load(tmp_path / "alone" / "units" / f"{name}.npz")
        for k in alone.files:
            np.testing.assert_array_equal(together[k], alone[k], err_msg=f"{name}: {k}")


def test_sweeps_refuse_physics_families_without_mjx():
    from sweeps import baseline_study, umbral

    for run, argv in (
        (umbral, ["--families", "foam"]),
        (umbral, ["--platform", "finger", "--families", "foam,power"]),
        (baseline_study, ["--test-families", "foam", "--train-families", "foam"]),
        (baseline_study, ["--platform", "finger", "--train-families", "foam"]),  # tests: laws
    ):
        args = run.build_parser().parse_args(argv + ["--out", "/nonexistent/never"])
        with pytest.raises(SystemExit, match="error: --"):
            (umbral._check_args if run is umbral else baseline_study.check_args)(args)
