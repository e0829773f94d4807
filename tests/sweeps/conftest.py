"""The one-process, one-device Fig. 6 sweep that the multi-device tests compare against; the small
baselines study's options.

tests/sweeps/test_sharding.py (4 forced devices in one process) and test_launch.py (2 processes
of 2 devices) sweep the same options (``--u-batch`` is not a result option: the CSV is the same
for any value), so one reference serves both; tests/conftest.py puts the two modules in one xdist
group, so it is built once.
"""

import pytest

from sweeps import umbral

# Uneven everywhere: 37 objects over 2 or 4 devices; 1 chunk per seed, so 3 simulation (and
# reach) units for 2 processes; --u-batch 1: 1 U stream per estimation call for 2 processes
# (4 devices).
MULTI_SWEEP = [
    "--objects",
    "37",
    "--umbrals",
    "0,10,50,100,1000",
    "--seeds",
    "3",
    "--u-batch",
    "1",
    "--no-progress",
    "--no-plot",
]


@pytest.fixture(scope="session")
def one_device_sweep(tmp_path_factory):
    """The folder of MULTI_SWEEP run in this process on one device."""
    out = tmp_path_factory.mktemp("one") / "out"
    umbral.main([*MULTI_SWEEP, "--devices", "1", "--out", str(out)])
    return out


# A small baselines study (test_baseline_study.py, test_baseline_rates.py: one xdist group, so its
# programs compile once): 12 objects, two noise levels, position-control samples.
BASELINE_STUDY = [
    "--objects",
    "12",
    "--seeds",
    "1",
    "--noise",
    "0,0.2",
    "--samples",
    "3",
    "--umbrals",
    "0,1e6",
    "--train",
    "4",
    "--time-batch",
    "24",
    "--time-reps",
    "1",
    "--points",
    "12",
    "--rows",
    "16",
    "--mode",
    "position",
]
