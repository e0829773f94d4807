"""Map files with column labels: written with the map, read back, optional."""

import os
import tempfile

import numpy as np
import pytest

import stiffjax as sj
from stiffjax.cli import mapfile


def test_labels_travel_with_the_map(learned, tmp_path):
    d, _ = learned
    tmap = sj.load_map(d / "map.npz")
    assert sj.load_map_labels(d / "map.npz") == [f"obj{k}" for k in range(6)]
    sj.save_map(tmp_path / "plain.npz", tmap)  # from Python, no labels: reads the same
    assert sj.load_map_labels(tmp_path / "plain.npz") is None
    back, labels = mapfile.read(str(tmp_path / "plain.npz"), "stiffjax add MAP INPUT")
    np.testing.assert_array_equal(np.asarray(back.z), np.asarray(tmap.z))
    assert labels == [""] * 6
    with pytest.raises(sj.StiffjaxInputError, match="5 labels for a map of 6 columns"):
        sj.save_map(tmp_path / "bad.npz", tmap, ["a"] * 5)
    assert not (tmp_path / "bad.npz").exists()
    assert mapfile.room(tmap) == "58 of 64 columns free"


def test_the_next_writer_removes_a_killed_writes_temporary_files(learned, tmp_path):
    """Temporaries named as an atomic write of map.npz names them (tempfile.mkstemp beside it)
    are removed once a writer holds map.npz's lock; another file's are not."""
    d, _ = learned
    m = tmp_path / "map.npz"
    m.write_bytes((d / "map.npz").read_bytes())
    mine = [tempfile.mkstemp(dir=tmp_path, prefix=".tmp-", suffix="map.npz") for _ in range(2)]
    other = tempfile.mkstemp(dir=tmp_path, prefix=".tmp-", suffix="other.npz")
    for fd, _ in [*mine, other]:
        os.write(fd, b"half a map")
        os.close(fd)
    lookalike = tmp_path / ".tmp-mymap.npz"  # not mkstemp's 8 random characters
    lookalike.write_bytes(b"a user's file")
    with mapfile.locked(str(m), "MAP"):
        left = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".tmp-"))
    assert left == sorted([os.path.basename(other[1]), lookalike.name])
    assert sj.load_map_labels(m) == [f"obj{k}" for k in range(6)]  # the map itself untouched
