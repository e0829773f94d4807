"""The Fig. 6 sweep script on the MJX gripper (CPU): outputs, trends, resume after an
interruption.  Its press calls have tests/sims/conftest.py's shape: tests/conftest.py runs this
module in the law gripper's xdist group (GROUPS), so the press program compiles once."""

import csv
import json

import pytest

from sweeps import umbral


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


MJX_SMALL = [
    "--platform",
    "gripper",
    "--objects",
    "24",
    "--umbrals",
    "0,20,1000",
    "--seeds",
    "1",
    "--no-progress",
    "--no-plot",
]


CALL = 6  # objects per press call: tests/sims/conftest.py's N (one compile for both)


@pytest.fixture(scope="module")
def small_calls():
    """The sweeps' MJX gripper pressing in calls of CALL objects (sims.load's chunk; on a CPU
    the sweep's default is 128, padding the 24 objects of MJX_SMALL up to it)."""
    sims = pytest.importorskip("sims")
    from sweeps import rigs

    load = rigs.load_rig

    def small(name, families=None, sensing="moving", impl="jax"):
        rig = load(name, families, sensing, impl)
        return (
            rig if rig.sim is None else rigs.Rig(rig.name, rig.units, sims.load(name, chunk=CALL))
        )

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(rigs, "load_rig", small)
        yield


@pytest.fixture(scope="module")
def mjx_done(tmp_path_factory, small_calls):
    out = tmp_path_factory.mktemp("mjx") / "gripper"
    umbral.main([*MJX_SMALL, "--out", str(out)])
    return out


def test_mjx_sweep_outputs_and_trends(mjx_done):
    """The Fig. 6 sweep on the MJX gripper (CPU, 24 objects): columns, config, trends."""
    rows = _rows(mjx_done / "umbral.csv")
    assert [float(r["umbral_percent"]) for r in rows] == [0.0, 20.0, 1000.0]
    assert set(umbral.CSV_COLUMNS) <= set(rows[0])
    cfg = json.loads((mjx_done / "config.json").read_text())
    assert cfg["options"]["platform"] == "gripper"
    size = [int(r["map_size"]) for r in rows]
    kept = int(rows[0]["objects"])
    assert kept + int(rows[0]["unpressed"]) == 24
    assert size[0] == 8 + kept and size[-1] == 8 and size[1] <= size[0]
    err = [float(r["error_percent_median"]) for r in rows]
    assert err[0] < err[-1]  # learning every object beats learning none
    assert all(0 <= float(r["novel_fraction"]) <= 1 for r in rows)


def test_mjx_sweep_resumes_with_the_same_csv(mjx_done, tmp_path, monkeypatch):
    out = tmp_path / "resumed"
    monkeypatch.setenv("STIFFJAX_ABORT_AFTER_UNITS", "2")
    with pytest.raises(KeyboardInterrupt):
        umbral.main([*MJX_SMALL, "--out", str(out)])
    monkeypatch.delenv("STIFFJAX_ABORT_AFTER_UNITS")
    umbral.main([*MJX_SMALL, "--out", str(out)])
    assert (out / "umbral.csv").read_text() == (mjx_done / "umbral.csv").read_text()
