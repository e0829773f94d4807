"""Map files (stiffjax.io): a saved map loads back equal, with the umask's mode; a missing or
foreign file and every damaged one refused naming the file and the field; provenance; the lock."""

import io
import os
import threading
import time
import zipfile

import numpy as np
import pytest

import stiffjax as sj
from stiffjax import cli, laws
from stiffjax import io as sjio

from . import training
from .training import F_MAX


def _map():
    """A small learned map's arrays (NumPy, as save_map stores them), from hand-made curves."""
    dt = np.linspace(0.0, 1.0, 8)
    dF = np.stack([k * dt**1.5 for k in (2.0, 4.0, 8.0)])
    tmap = sj.learn_map(dF, np.stack([dt] * 3), rows=8, capacity=5)
    return {n: np.asarray(getattr(tmap, n)) for n in sj.TopoMap._fields}


def _write(path, arrays, extra=None, fmt="stiffjax.TopoMap", version=1):
    np.savez(
        path, __format__=np.asarray(fmt), __version__=np.asarray(version), **arrays, **(extra or {})
    )
    return path


def _edit(**fields):
    a = _map()
    a.update(fields)
    return a


BAD = [
    ("size beyond capacity", lambda a: _edit(size=np.int32(9)), "field size is 9, outside 0..5"),
    ("negative size", lambda a: _edit(size=np.int32(-68)), "field size is -68"),
    ("gap 0", lambda a: _edit(gap=np.float32(0.0)), "field gap is 0.0, not > 0"),
    (
        "decreasing rows",
        lambda a: _edit(row_dF=a["row_dF"][::-1].copy()),
        "field row_dF is not an increasing grid",
    ),
    (
        "NaN z",
        lambda a: _edit(z=np.where(np.eye(8, 5, dtype=bool), np.nan, a["z"]).astype(np.float32)),
        "field z holds non-finite values",
    ),
    ("inf col_mean", lambda a: _edit(col_mean=np.full(5, np.inf, np.float32)), "field col_mean"),
    (
        "active of another length",
        lambda a: _edit(active=np.ones(7, bool)),
        "field active has shape (7,)",
    ),
    (
        "active not size columns",
        lambda a: _edit(active=np.array([0, 1, 1, 1, 1], bool)),
        "field active marks 4 columns active, not size = 3",
    ),
    ("z not 2-D", lambda a: _edit(z=a["z"][0]), "field z has shape (5,)"),
    (
        "rows of another length",
        lambda a: _edit(row_dF=a["row_dF"][:5]),
        "field row_dF has shape (5,)",
    ),
    ("size a float", lambda a: _edit(size=np.float32(3.0)), "field size has dtype float32"),
]


@pytest.mark.parametrize("name, make, match", BAD, ids=[b[0] for b in BAD])
def test_damaged_fields_are_named(tmp_path, name, make, match):
    p = _write(tmp_path / "m.npz", make(_map()))
    with pytest.raises(
        sj.StiffjaxInputError, match="m.npz: " + match.replace("(", r"\(").replace(")", r"\)")
    ):
        sj.load_map(p)


def test_damaged_files_are_refused_naming_file_and_field(tmp_path, capsys):
    good = _write(tmp_path / "good.npz", _map())
    data = good.read_bytes()
    cases = {}
    # a truncated download: not a zip at all (BadZipFile)
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    cases["cut.npz"] = "cannot read map file"
    # a zip whose member is cut short (EOFError / ValueError inside a field)
    buf = io.BytesIO()
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(buf, "w") as dst:
        for item in src.infolist():
            body = src.read(item)
            dst.writestr(item, body[: len(body) // 2] if item.filename == "z.npy" else body)
    (tmp_path / "short_member.npz").write_bytes(buf.getvalue())
    cases["short_member.npz"] = "field z"
    # a corrupt member: its CRC fails (BadZipFile raised on reading the field)
    raw = bytearray(data)
    i = raw.find(b"z.npy")  # its local header; the array's bytes follow the 128-byte npy header
    raw[i + 5 + 128 + 40] ^= 0xFF
    (tmp_path / "flipped.npz").write_bytes(bytes(raw))
    cases["flipped.npz"] = "field"
    # pickled labels: never unpickled, refused
    _write(tmp_path / "pickled.npz", _map(), {"__labels__": np.array(["a", 1, None], dtype=object)})
    cases["pickled.npz"] = "field __labels__ holds pickled Python objects"
    # a pickled field of the map itself
    a = _map()
    a["gap"] = np.array([object()], dtype=object)
    _write(tmp_path / "pickled_gap.npz", a)
    cases["pickled_gap.npz"] = "field gap holds pickled Python objects"
    # an unknown format version, a missing field
    _write(tmp_path / "v0.npz", _map(), version=0)
    cases["v0.npz"] = "field __version__ is array(0), not a map format version"
    _write(tmp_path / "v9.npz", _map(), version=9)
    cases["v9.npz"] = "upgrade stiffjax"
    a = _map()
    del a["gap"]
    _write(tmp_path / "nogap.npz", a)
    cases["nogap.npz"] = "lacks fields ['gap']"
    _write(tmp_path / "labels2d.npz", _map(), {"__labels__": np.array([["a", "b"]])})
    cases["labels2d.npz"] = "field __labels__ must be a 1-D array of strings"
    for name, match in cases.items():
        p = tmp_path / name
        with pytest.raises(
            sj.StiffjaxInputError,
            match=match.replace("[", r"\[").replace("(", r"\(").replace(")", r"\)"),
        ) as e:
            sj.load_map(p)
            sj.load_map_labels(p)
        assert name in str(e.value)
        # the command line: one line, exit 2, naming the file
        (tmp_path / "s.csv").write_text("dF,dtheta\n0.1,0.1\n0.2,0.2\n")
        rc = cli.main(["estimate", str(p), str(tmp_path / "s.csv"), "--force", "1"])
        err = capsys.readouterr().err
        assert rc == 2 and name in err and len(err.strip().splitlines()) == 1, (name, err)


def test_provenance_round_trip_and_damage(tmp_path):
    tmap = sj.load_map(_write(tmp_path / "a.npz", _map()))
    prov = {"noise": 0.02, "joint": "finger_joint", "dF_range": [0.0, 10.0]}
    sjio.save_map(tmp_path / "b.npz", tmap, ["x", "y", "z"], provenance=prov)
    assert sjio.load_map_provenance(tmp_path / "b.npz") == prov
    assert sjio.load_map_provenance(tmp_path / "a.npz") is None
    _write(tmp_path / "c.npz", _map(), {"__provenance__": np.asarray("[1, 2]")})
    with pytest.raises(sj.StiffjaxInputError, match="field __provenance__ is not a JSON object"):
        sjio.load_map_provenance(tmp_path / "c.npz")


def test_map_lock_is_exclusive(tmp_path):
    """A second holder waits until the first lets go (threads: flock locks per open file)."""
    p = tmp_path / "m.npz"
    order = []

    def second():
        with sjio.map_lock(p):
            order.append("second")

    with sjio.map_lock(p):
        t = threading.Thread(target=second)
        t.start()
        time.sleep(0.2)
        order.append("first done")
    t.join(5)
    assert order == ["first done", "second"]
    assert os.path.exists(str(p) + ".lock") and not p.exists()
    with sjio.map_lock(p):
        with pytest.raises(TimeoutError, match="held the map's lock"):
            with sjio.map_lock(p, timeout=0.05):
                pass


def test_save_load_roundtrip(tmp_path):
    tmap = training.training_map()
    p = tmp_path / "map.npz"
    sj.save_map(p, tmap)
    back = sj.load_map(p)
    for a, b in zip(tmap, back):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".tmp-")]


def test_saved_files_get_the_umask_mode_not_mkstemps_0600(tmp_path):
    """A map (and every atomically written result) is readable as open() would have made it."""
    old = os.umask(0o022)
    try:
        sj.save_map(
            tmp_path / "a.npz",
            sj.learn_map(
                *laws.learning_curves(laws.training_objects(2), F_MAX, 8), rows=8, capacity=2
            ),
        )
        os.umask(0o027)
        from stiffjax.io import atomic_write_bytes

        atomic_write_bytes(tmp_path / "b.bin", b"x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.npz").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "b.bin").stat().st_mode & 0o777 == 0o640


def test_load_map_errors(tmp_path):
    with pytest.raises(sj.StiffjaxInputError, match="no such map"):
        sj.load_map(tmp_path / "missing.npz")
    p = tmp_path / "other.npz"
    np.savez(p, a=np.zeros(3))
    with pytest.raises(sj.StiffjaxInputError, match="not a stiffjax map"):
        sj.load_map(p)
