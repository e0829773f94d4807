"""The baselines study's methods (sweeps.baseline_methods): the rows' names, in the order of
estimate_all's rows (the fits, the nearest curve, the map at every U).  estimate_all itself runs in
the study (test_baseline_study.py)."""

from stiffjax import baselines
from sweeps import baseline_methods


def test_method_names_are_the_fits_the_nearest_curve_then_the_map_at_every_umbral():
    assert baseline_methods.map_label(0.0) == "map U=0%"
    assert baseline_methods.map_label(12.5) == "map U=12.5%"
    assert baseline_methods.map_label(1e6) == "map U=1e+06%"
    names = baseline_methods.method_names([0.0, 10.0, 1e6])
    assert names == [
        "linear",
        "power_law",
        "hunt_crossley",
        "exponential",
        "rls_linear",
        "rls_power",
        "nearest_curve",
        "map U=0%",
        "map U=10%",
        "map U=1e+06%",
    ]
    assert tuple(names[: len(baselines.MODEL_FITS)]) == baseline_methods.FIT_NAMES
