"""Map files with column labels: written with the map, read back, optional."""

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
