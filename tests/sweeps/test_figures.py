"""The paper's figures (python -m sweeps.figures; Figs. 9 and 12's data from sweeps.fig_vam): a
smoke run of Figs. 2, 9 and 12 and one analytic reference each: Fig. 2's curves rise from contact,
Fig. 9's GO columns are G(t) = t² / (A² + t²)."""

import json

import numpy as np

from sweeps import figures


def test_figures_script_writes_figs_2_9_12(tmp_path):
    figures.main(["--out", str(tmp_path), "--only", "2,9,12"])
    assert json.loads((tmp_path / "config.json").read_text())["options"]["only"] == "2,9,12"
    for name in ("fig02_learning_curves", "fig09_go", "fig12_tensions"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000 and (
            tmp_path / f"{name}.csv"
        ).exists()
    curves = np.genfromtxt(tmp_path / "fig02_learning_curves.csv", delimiter=",", names=True)
    for o in np.unique(curves["object"]):
        c = curves[curves["object"] == o]
        assert np.all(np.diff(c["dtheta"]) > 0) and np.all(np.diff(c["dF"]) >= 0)
    go = np.genfromtxt(tmp_path / "fig09_go.csv", delimiter=",", names=True)
    t = go["t_s"]
    for A in (0.05, 0.1, 0.2, 0.4):
        np.testing.assert_allclose(
            go[f"G_A{A:g}".replace(".", "")], t**2 / (A**2 + t**2), rtol=1e-5, atol=1e-7
        )
