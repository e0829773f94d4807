"""The consistency study (python -m sweeps.consistency): the monotone generator never commands a
smaller Δθ_T for a larger target nor leaves the samples' bracket, in force and position control;
the paper's Eqs. 5-6 do, in force control (the failure it was written to count)."""

import csv

from sweeps import consistency


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_consistency_study_counts_what_the_paper_path_gets_wrong(tmp_path):
    rows = consistency.run(
        consistency.build_parser().parse_args(
            ["--objects", "40", "--targets", "12", "--out", str(tmp_path)]
        )
    )
    by = {(r["generator"], r["sampling"]): r for r in rows}
    for mode in ("force", "position"):
        assert by[("monotone", mode)]["non_monotone"] == 0
        assert by[("monotone", mode)]["bracket_violations"] == 0
    assert by[("paper", "force")]["non_monotone"] > 0  # the failure, reproduced
    assert _rows(tmp_path / "consistency.csv")[0]["generator"] == "monotone"
